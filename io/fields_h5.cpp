// fields.h5 through HDF5's C++ API (layout in fields_h5.hpp and SPEC.md, "A run directory").
//
// The format choices are those of snapshots.h5 (snapshot_h5.cpp, "Format choices"): the
// earliest file format, /frames a compact group whose object header is preallocated so that an
// append only fills a free link slot in place, one open-append-flush-close per frame.
// Datasets are contiguous and uncompressed: a frame of the paper's grid (21 x 121 points, every
// field) is 1 MB of doubles whose mantissas do not compress.
#include "io/fields_h5.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "io/h5_util.hpp"

namespace hopper {
namespace {

using h5::describe;
using h5::fail;

// Links that /frames's object header is sized for at creation (40 bytes each).
constexpr unsigned kPreallocatedFrames = 1024;

// Every array of a frame: its dataset name, where it is in FieldFrame, its components per grid
// point (1 scalar, 3 vector, 9 tensor) and, for the six fields of SPEC.md, its flag in
// FieldSelection (nullptr for the parts of stress and couple stress).
struct Array {
  const char* name;
  std::vector<double> FieldFrame::*values;
  hsize_t components;
  bool FieldSelection::*flag;
};

constexpr Array kArrays[] = {
    {"density", &FieldFrame::density, 1, &FieldSelection::density},
    {"velocity", &FieldFrame::velocity, 3, &FieldSelection::velocity},
    {"angular_velocity", &FieldFrame::angular_velocity, 3, &FieldSelection::angular_velocity},
    {"spin_supply", &FieldFrame::spin_supply, 3, &FieldSelection::spin_supply},
    {"stress", &FieldFrame::stress, 9, &FieldSelection::stress},
    {"stress_kinetic", &FieldFrame::stress_kinetic, 9, nullptr},
    {"stress_contact", &FieldFrame::stress_contact, 9, nullptr},
    {"stress_wall", &FieldFrame::stress_wall, 9, nullptr},
    {"couple_stress", &FieldFrame::couple_stress, 9, &FieldSelection::couple_stress},
    {"couple_stress_kinetic", &FieldFrame::couple_stress_kinetic, 9, nullptr},
    {"couple_stress_contact", &FieldFrame::couple_stress_contact, 9, nullptr},
    {"couple_stress_wall", &FieldFrame::couple_stress_wall, 9, nullptr},
};

const Array* find_array(const std::string& name) {
  for (const Array& a : kArrays) {
    if (name == a.name) return &a;
  }
  return nullptr;
}

// The dataspace of an array on an nz x nr grid: (nz, nr), (nz, nr, 3) or (nz, nr, 3, 3).
std::vector<hsize_t> dims_of(const Array& a, std::size_t nz, std::size_t nr) {
  std::vector<hsize_t> dims = {nz, nr};
  if (a.components == 3) dims.push_back(3);
  if (a.components == 9) dims.insert(dims.end(), {3, 3});
  return dims;
}

void write_array(H5::Group& g, const char* name, const std::vector<hsize_t>& dims,
                 const double* data) {
  H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DSetCreatPropList plist;
  plist.setFillTime(H5D_FILL_TIME_NEVER);  // every value is written at once
  H5::DataSet ds = g.createDataSet(name, H5::PredType::IEEE_F64LE, space, plist);
  ds.write(data, H5::PredType::NATIVE_DOUBLE);
}

std::vector<hsize_t> dims_in_file(const H5::DataSet& ds) {
  H5::DataSpace space = ds.getSpace();
  std::vector<hsize_t> dims(static_cast<std::size_t>(std::max(0, space.getSimpleExtentNdims())));
  if (!dims.empty()) space.getSimpleExtentDims(dims.data());
  return dims;
}

std::string dims_text(const std::vector<hsize_t>& dims) {
  std::string s = "(";
  for (std::size_t k = 0; k < dims.size(); ++k) s += (k ? " x " : "") + std::to_string(dims[k]);
  return s + ")";
}

std::vector<double> read_vector(const H5::Group& g, const std::string& path,
                                const std::string& where, const char* name) {
  if (!g.nameExists(name)) fail(path, "missing dataset " + where + "/" + name);
  H5::DataSet ds = g.openDataSet(name);
  const std::vector<hsize_t> dims = dims_in_file(ds);
  if (dims.size() != 1) fail(path, where + "/" + name + " is not 1-d: " + dims_text(dims));
  std::vector<double> v(dims[0]);
  if (!v.empty()) ds.read(v.data(), H5::PredType::NATIVE_DOUBLE);
  return v;
}

std::vector<std::string> split_names(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t end = std::min(s.find(',', start), s.size());
    if (end > start) out.push_back(s.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

// Whether a frame can be read whole: its attributes, and every dataset its `fields` attribute
// names with the grid's shape. Only the last frame can fail this in a file that this code
// wrote: a process killed during an append leaves that one linked but partly written.
bool complete(const H5::H5File& file, const std::string& key, std::size_t nz, std::size_t nr) {
  try {
    H5::Group g = file.openGroup("/frames/" + key);
    for (const char* a : {"time", "discharge_time", "kernel", "fields", "complete"}) {
      if (!g.attrExists(a)) return false;
    }
    double t = 0;
    g.openAttribute("time").read(H5::PredType::NATIVE_DOUBLE, &t);
    g.openAttribute("discharge_time").read(H5::PredType::NATIVE_DOUBLE, &t);
    H5::Attribute fa = g.openAttribute("fields");
    H5std_string fields;
    fa.read(fa.getStrType(), fields);
    for (const std::string& name : split_names(fields)) {
      const Array* a = find_array(name);
      if (a == nullptr || !g.nameExists(name)) return false;
      if (dims_in_file(g.openDataSet(name)) != dims_of(*a, nz, nr)) return false;
    }
    return true;
  } catch (const H5::Exception&) {
    return false;
  }
}

using Keys = h5::Keys;

FieldsGrid read_grid(const H5::H5File& file, const std::string& path) {
  if (!file.nameExists("grid") || !file.nameExists("frames")) {
    fail(path, "not a fields file: no /grid and /frames groups");
  }
  H5::Group g = file.openGroup("grid");
  return {read_vector(g, path, "/grid", "r"), read_vector(g, path, "/grid", "z")};
}

Keys frame_keys(const H5::H5File& file, const std::string& path, const FieldsGrid& grid) {
  return h5::keys_checking_last(file.openGroup("frames"), path, "/frames",
                                [&](const std::string& key) {
                                  return complete(file, key, grid.z.size(), grid.r.size());
                                });
}

}  // namespace

FieldsWriter::FieldsWriter(std::string path, const std::vector<double>& r,
                           const std::vector<double>& z, const FieldsFileAttributes& attributes)
    : path_(std::move(path)), nr_(r.size()), nz_(z.size()) {
  h5::quiet();
  if (r.empty() || z.empty()) fail(path_, "cannot create a fields file with an empty grid");
  // Made under another name and renamed into place: a process killed while creating it leaves
  // no fields.h5 rather than one that cannot be opened.
  const std::string making = path_ + ".creating";
  try {
    H5::H5File file(making, H5F_ACC_TRUNC);
    h5::write_string_attribute(file, "kernel", attributes.kernel);
    h5::write_double_attribute(file, "spatial_width", attributes.spatial_width);
    h5::write_double_attribute(file, "temporal_width", attributes.temporal_width);
    h5::write_double_attribute(file, "sample_interval", attributes.sample_interval);
    h5::write_int_attribute(file, "azimuthal_samples", attributes.azimuthal_samples);
    h5::write_int_attribute(file, "symmetric_two_point", attributes.symmetric_two_point ? 1 : 0);
    h5::write_double_attribute(file, "grid_spacing", attributes.grid_spacing);
    H5::Group grid = file.createGroup("grid");
    write_array(grid, "r", {r.size()}, r.data());
    write_array(grid, "z", {z.size()}, z.data());
    grid.close();
    h5::create_compact_group(file, path_, "frames", kPreallocatedFrames);
    file.close();
  } catch (const H5::Exception& e) {
    std::error_code ec;
    std::filesystem::remove(making, ec);
    fail(path_, "cannot create the file: " + describe(e));
  }
  std::error_code ec;
  std::filesystem::rename(making, path_, ec);
  if (ec) fail(path_, "cannot create the file: " + ec.message());
}

FieldsWriter FieldsWriter::reopen(std::string path, int keep) {
  const FieldsGrid grid = read_fields_grid(path);
  h5::truncate_records(path, "frames", keep, [&](const H5::H5File& file, const std::string& key) {
    return complete(file, key, grid.z.size(), grid.r.size());
  });
  FieldsWriter w;
  w.path_ = std::move(path);
  w.nr_ = grid.r.size();
  w.nz_ = grid.z.size();
  w.count_ = keep;
  return w;
}

void FieldsWriter::append(const FieldFrame& f, const FrameAttributes& at) {
  h5::quiet();
  const std::string key = h5::key_of(count_);
  if (f.nr != nr_ || f.nz != nz_) {
    fail(path_, "frame " + key + " has a grid of " + std::to_string(f.nz) + " x " +
                    std::to_string(f.nr) + " points, the file " + std::to_string(nz_) + " x " +
                    std::to_string(nr_));
  }
  std::string fields;
  for (const Array& a : kArrays) {
    const std::vector<double>& v = f.*a.values;
    if (v.empty()) {
      if (a.flag != nullptr && f.present.*a.flag) {
        fail(path_, std::string("frame ") + key + " says " + a.name + " is present but has none");
      }
      continue;
    }
    if (v.size() != nz_ * nr_ * a.components) {
      fail(path_, std::string("frame ") + key + ": " + a.name + " has " + std::to_string(v.size()) +
                      " values, not " + std::to_string(nz_ * nr_ * a.components));
    }
    if (!fields.empty()) fields += ",";
    fields += a.name;
  }

  std::uintmax_t raw = 0;
  for (const Array& a : kArrays) raw += (f.*a.values).size() * sizeof(double);
  h5::ensure_room(path_, raw + raw / 10 + (32u << 10));
  H5::H5File file = h5::open_file(path_, H5F_ACC_RDWR);
  try {
    H5::Group g = file.createGroup("/frames/" + key);
    h5::write_double_attribute(g, "time", f.time);
    h5::write_double_attribute(g, "discharge_time", f.discharge_time);
    h5::write_string_attribute(g, "kernel", at.kernel);
    h5::write_double_attribute(g, "spatial_width", at.spatial_width);
    h5::write_double_attribute(g, "temporal_width", at.temporal_width);
    h5::write_double_attribute(g, "sample_interval", at.sample_interval);
    h5::write_double_attribute(g, "requested_time", at.requested_time);
    h5::write_int_attribute(g, "samples", at.samples);
    h5::write_int_attribute(g, "complete", at.complete ? 1 : 0);
    h5::write_string_attribute(g, "fields", fields);
    for (const Array& a : kArrays) {
      const std::vector<double>& v = f.*a.values;
      if (!v.empty()) write_array(g, a.name, dims_of(a, nz_, nr_), v.data());
    }
    g.close();
    file.flush(H5F_SCOPE_GLOBAL);
    file.close();
  } catch (const H5::Exception& e) {
    const std::string what = describe(e);
    // Best effort: drop the partial group so that the next append can reuse the key.
    try {
      if (file.getId() >= 0 && file.nameExists("/frames/" + key)) file.unlink("/frames/" + key);
      file.close();
    } catch (const H5::Exception&) {
    }
    fail(path_, "cannot append frame " + key + ": " + what);
  }
  ++count_;
}

FieldsGrid read_fields_grid(const std::string& path) {
  h5::quiet();
  H5::H5File file = h5::open_file(path, H5F_ACC_RDONLY);
  try {
    return read_grid(file, path);
  } catch (const H5::Exception& e) {
    fail(path, "cannot read the grid: " + describe(e));
  }
}

std::vector<FieldFrameInfo> list_field_frames(const std::string& path) {
  h5::quiet();
  H5::H5File file = h5::open_file(path, H5F_ACC_RDONLY);
  try {
    const FieldsGrid grid = read_grid(file, path);
    std::vector<FieldFrameInfo> out;
    for (std::string& key : frame_keys(file, path, grid).complete) {
      const std::string object = "/frames/" + key;
      H5::Group g = file.openGroup(object);
      FieldFrameInfo info;
      info.time = h5::read_double_attribute(g, path, object, "time");
      info.discharge_time = h5::read_double_attribute(g, path, object, "discharge_time");
      info.requested_time = g.attrExists("requested_time")
                                ? h5::read_double_attribute(g, path, object, "requested_time")
                                : info.discharge_time;
      info.complete = h5::read_int_attribute(g, path, object, "complete") != 0;
      info.key = std::move(key);
      out.push_back(std::move(info));
    }
    return out;
  } catch (const H5::Exception& e) {
    fail(path, "cannot list frames: " + describe(e));
  }
}

StoredFieldFrame read_field_frame(const std::string& path, const std::string& key,
                                  const FieldSelection* only) {
  h5::quiet();
  H5::H5File file = h5::open_file(path, H5F_ACC_RDONLY);
  try {
    FieldsGrid grid = read_grid(file, path);
    const Keys keys = frame_keys(file, path, grid);
    if (!h5::valid_key(key) ||
        std::find(keys.complete.begin(), keys.complete.end(), key) == keys.complete.end()) {
      std::string msg = key == keys.incomplete && !key.empty()
                            ? "frame " + key + " is incomplete (its writer was interrupted)"
                            : "no frame " + key;
      fail(path, msg + (keys.complete.empty() ? std::string(" (the file has no frames)")
                                              : " (has " + keys.complete.front() + ".." +
                                                    keys.complete.back() + ")"));
    }
    const std::string object = "/frames/" + key;
    H5::Group g = file.openGroup(object);
    StoredFieldFrame out;
    FieldFrame& f = out.frame;
    f.nr = grid.r.size();
    f.nz = grid.z.size();
    f.r = std::move(grid.r);
    f.z = std::move(grid.z);
    f.time = h5::read_double_attribute(g, path, object, "time");
    f.discharge_time = h5::read_double_attribute(g, path, object, "discharge_time");
    FrameAttributes& at = out.attributes;
    at.kernel = h5::read_string_attribute(g, path, object, "kernel");
    at.spatial_width = h5::read_double_attribute(g, path, object, "spatial_width");
    at.temporal_width = h5::read_double_attribute(g, path, object, "temporal_width");
    // The extras are this code's: a file without them still reads, with the defaults.
    const auto optional_double = [&](const char* name, double def) {
      return g.attrExists(name) ? h5::read_double_attribute(g, path, object, name) : def;
    };
    at.sample_interval = optional_double("sample_interval", 0);
    at.requested_time = optional_double("requested_time", f.discharge_time);
    at.samples = g.attrExists("samples")
                     ? static_cast<int>(h5::read_int_attribute(g, path, object, "samples"))
                     : 0;
    at.complete =
        !g.attrExists("complete") || h5::read_int_attribute(g, path, object, "complete") != 0;
    f.present = FieldSelection{false, false, false, false, false, false};
    for (const Array& a : kArrays) {
      if (!g.nameExists(a.name)) continue;
      if (only != nullptr && (a.flag == nullptr || !(only->*a.flag))) continue;
      H5::DataSet ds = g.openDataSet(a.name);
      const std::vector<hsize_t> want = dims_of(a, f.nz, f.nr), got = dims_in_file(ds);
      if (got != want) {
        fail(path,
             object + "/" + a.name + " has shape " + dims_text(got) + ", not " + dims_text(want));
      }
      std::vector<double>& v = f.*a.values;
      v.resize(f.nz * f.nr * a.components);
      ds.read(v.data(), H5::PredType::NATIVE_DOUBLE);
      if (a.flag != nullptr) f.present.*a.flag = true;
    }
    return out;
  } catch (const H5::Exception& e) {
    fail(path, "cannot read frame " + key + ": " + describe(e));
  }
}

FieldPointSeries read_field_point(const std::string& path, std::size_t ir, std::size_t iz) {
  h5::quiet();
  H5::H5File file = h5::open_file(path, H5F_ACC_RDONLY);
  try {
    const FieldsGrid grid = read_grid(file, path);
    const std::size_t nr = grid.r.size(), nz = grid.z.size();
    if (ir >= nr || iz >= nz) {
      fail(path, "grid point (" + std::to_string(ir) + ", " + std::to_string(iz) +
                     ") outside the grid of " + std::to_string(nr) + " x " + std::to_string(nz));
    }
    FieldPointSeries out;
    out.ir = ir;
    out.iz = iz;
    out.r = grid.r[ir];
    out.z = grid.z[iz];
    for (std::string& key : frame_keys(file, path, grid).complete) {
      const std::string object = "/frames/" + key;
      H5::Group g = file.openGroup(object);
      FieldPointFrame f;
      f.info.time = h5::read_double_attribute(g, path, object, "time");
      f.info.discharge_time = h5::read_double_attribute(g, path, object, "discharge_time");
      f.info.requested_time = g.attrExists("requested_time")
                                  ? h5::read_double_attribute(g, path, object, "requested_time")
                                  : f.info.discharge_time;
      f.info.complete =
          !g.attrExists("complete") || h5::read_int_attribute(g, path, object, "complete") != 0;
      for (const Array& a : kArrays) {
        if (!g.nameExists(a.name)) continue;
        H5::DataSet ds = g.openDataSet(a.name);
        const std::vector<hsize_t> want = dims_of(a, nz, nr);
        if (dims_in_file(ds) != want) {
          fail(path, object + "/" + a.name + " has shape " + dims_text(dims_in_file(ds)) +
                         ", not " + dims_text(want));
        }
        // The point's components: (1, 1[, 3[, 3]]) from (iz, ir[, 0[, 0]]).
        std::vector<hsize_t> start(want.size(), 0), count = want;
        start[0] = iz;
        start[1] = ir;
        count[0] = count[1] = 1;
        H5::DataSpace in_file = ds.getSpace();
        in_file.selectHyperslab(H5S_SELECT_SET, count.data(), start.data());
        const hsize_t n = a.components;
        H5::DataSpace in_memory(1, &n);
        FieldPointValues v{a.name, std::vector<double>(a.components)};
        ds.read(v.values.data(), H5::PredType::NATIVE_DOUBLE, in_memory, in_file);
        f.fields.push_back(std::move(v));
      }
      f.info.key = std::move(key);
      out.frames.push_back(std::move(f));
    }
    return out;
  } catch (const H5::Exception& e) {
    fail(path, "cannot read the grid point: " + describe(e));
  }
}

}  // namespace hopper
