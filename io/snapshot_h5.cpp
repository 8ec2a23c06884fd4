// snapshots.h5 through HDF5's C++ API (layout in snapshot_h5.hpp and SPEC.md, "A run directory").
//
// Format choices, and why:
// - The library's default (earliest) file format. The 1.10 "latest" format marks the superblock
//   as open-for-write, and a writer killed with the file open would leave a file that nothing
//   opens without `h5clear`; the old format has no such flag.
// - What a killed append can break. HDF5 keeps the metadata of an append in its cache and
//   writes it at close in no particular order, with the superblock (and the end-of-file address
//   in it) among the last. An append that changes an existing object so that it refers to a new
//   one can thus leave, on disk, an old object pointing at one not yet written or past the
//   recorded end of file. With the default layout of a group (a B-tree of symbol-table nodes of
//   8 entries) every few appends split a node and rewrite the B-tree: a SIGKILL then made
//   /snapshots unlistable, every snapshot lost, in 20 of 1500 random kills. So /snapshots is a
//   compact group instead, all its links in one object header that is preallocated at
//   creation for kPreallocatedSnapshots links: an append then only fills a free slot of that
//   header in place, and the one new object it refers to is the new snapshot, which is the
//   only thing a kill can lose. (Past kPreallocatedSnapshots, HDF5 chains a further header
//   chunk and the risk returns.) A last snapshot left partly written is recognised on reading
//   (`complete`) and not listed.
// - Integer datasets of more than kChunkThreshold rows (ids, contact ids, walls) are chunked
//   with shuffle + gzip level 1: they shrink several-fold for well under a millisecond. Double
//   datasets are contiguous and uncompressed: their mantissas are noise, and for 24,000
//   particles (a resting packing) gzip 1 + shuffle took an append from 0.8 ms to 48 ms and from
//   5 ms to 195 ms with 70,000 contacts, for files only 13% smaller (1.93 -> 1.67 MB,
//   10.4 -> 9.0 MB). kCompressFloats turns it on. Zero-row datasets have an explicit
//   {0} / {0, 3} dataspace, which h5py reads as empty arrays.
// - Files are opened only for the duration of one call. HDF5 locks an open file (flock: shared
//   for readers, exclusive for the writer), so a reader and the writer can find each other's
//   lock: both wait for it a bounded time (h5::busy_wait()) instead of failing at once.
#include "io/snapshot_h5.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include "io/h5_util.hpp"
#include "io/snapshot_group.hpp"

namespace hopper {

using h5::describe;
using h5::error_stack;
using h5::fail;
using h5::key_of;
using h5::open_file;
using h5::valid_key;
using h5::write_attribute;

static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double),
              "Eigen::Vector3d must be three packed doubles: arrays of it are written directly");

namespace {

constexpr hsize_t kChunkThreshold = 4096;  // rows; at most this many: contiguous, uncompressed
constexpr hsize_t kChunkRows = 65536;      // most rows per chunk (512 KiB of int64)
// Whether double datasets are compressed too (see "Format choices" above for the numbers).
constexpr bool kCompressFloats = false;
// Links that /snapshots's object header is sized for at creation (40 bytes each).
constexpr unsigned kPreallocatedSnapshots = 4096;

}  // namespace

// ---- writing -------------------------------------------------------------------------------

void write_dataset(H5::Group& g, const char* name, const H5::PredType& file_type,
                   const H5::PredType& mem_type, const void* data, hsize_t rows, hsize_t cols) {
  const int rank = cols == 1 ? 1 : 2;
  const hsize_t dims[2] = {rows, cols};
  H5::DataSpace space(rank, dims);
  H5::DSetCreatPropList plist;
  plist.setFillTime(H5D_FILL_TIME_NEVER);  // every value is written at once
  const bool compress = kCompressFloats || file_type != H5::PredType::IEEE_F64LE;
  if (compress && rows > kChunkThreshold) {
    // Equal chunks: a last chunk of a few rows would still take a whole chunk's space.
    const hsize_t chunks = (rows + kChunkRows - 1) / kChunkRows;
    const hsize_t chunk[2] = {(rows + chunks - 1) / chunks, cols};
    plist.setChunk(rank, chunk);
    plist.setShuffle();
    plist.setDeflate(1);
  }
  H5::DataSet ds = g.createDataSet(name, file_type, space, plist);
  if (rows > 0) ds.write(data, mem_type);
}

void write_vectors(H5::Group& g, const char* name, const std::vector<Eigen::Vector3d>& v) {
  write_dataset(g, name, H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, v.data(), v.size(),
                3);
}

namespace {

void write_contacts(H5::Group& parent, const std::vector<ContactRecord>& contacts) {
  H5::Group g = parent.createGroup("contacts");
  const std::size_t m = contacts.size();
  // ContactRecord is an array of structs; each column is gathered into one scratch buffer.
  std::vector<std::int64_t> ids(m);
  for (std::size_t k = 0; k < m; ++k) ids[k] = contacts[k].i;
  write_dataset(g, "i", H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, ids.data(), m, 1);
  for (std::size_t k = 0; k < m; ++k) ids[k] = contacts[k].j;
  write_dataset(g, "j", H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, ids.data(), m, 1);
  {
    std::vector<int> wall(m);
    for (std::size_t k = 0; k < m; ++k) wall[k] = contacts[k].wall;
    write_dataset(g, "wall", H5::PredType::STD_I32LE, H5::PredType::NATIVE_INT, wall.data(), m, 1);
  }
  std::vector<Eigen::Vector3d> v(m);
  const auto column = [&](const char* name, Eigen::Vector3d ContactRecord::*field) {
    for (std::size_t k = 0; k < m; ++k) v[k] = contacts[k].*field;
    write_vectors(g, name, v);
  };
  column("force", &ContactRecord::force);
  column("normal_force", &ContactRecord::normal_force);
  column("torque_i", &ContactRecord::torque_i);
  column("torque_j", &ContactRecord::torque_j);
  column("point", &ContactRecord::point);
}

}  // namespace

// ---- reading -------------------------------------------------------------------------------

template <class T>
void read_dataset(const H5::Group& g, const Place& at, const char* name,
                  const H5::PredType& mem_type, hsize_t cols, std::vector<T>& out,
                  long long rows) {
  const std::string where = at.object + "/" + name;
  if (!g.nameExists(name)) fail(at.path, "missing dataset " + where);
  H5::DataSet ds = g.openDataSet(name);
  H5::DataSpace space = ds.getSpace();
  const int rank = space.getSimpleExtentNdims();
  hsize_t dims[2] = {0, 0};
  if (rank != (cols == 1 ? 1 : 2)) fail(at.path, where + " has rank " + std::to_string(rank));
  space.getSimpleExtentDims(dims);
  if (cols != 1 && dims[1] != cols) {
    fail(at.path,
         where + " has " + std::to_string(dims[1]) + " columns, not " + std::to_string(cols));
  }
  if (rows >= 0 && dims[0] != static_cast<hsize_t>(rows)) {
    fail(at.path, where + " has " + std::to_string(dims[0]) + " rows, not " + std::to_string(rows));
  }
  out.resize(dims[0]);
  if (dims[0] > 0) ds.read(out.data(), mem_type);
}
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<double>&, long long);
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<std::int64_t>&, long long);
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<int>&, long long);
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<std::uint32_t>&, long long);
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<std::uint8_t>&, long long);
template void read_dataset(const H5::Group&, const Place&, const char*, const H5::PredType&,
                           hsize_t, std::vector<Eigen::Vector3d>&, long long);

namespace {

double read_double_attribute(const H5::Group& g, const Place& at, const char* name) {
  return h5::read_double_attribute(g, at.path, at.object, name);
}

// Rows of dataset `name` in `g`; throws H5::Exception when it cannot be opened.
hsize_t rows_of(const H5::Group& g, const char* name) {
  H5::DataSpace space = g.openDataSet(name).getSpace();
  hsize_t dims[2] = {0, 0};
  if (space.getSimpleExtentNdims() < 1 || space.getSimpleExtentNdims() > 2) return ~hsize_t{0};
  space.getSimpleExtentDims(dims);
  return dims[0];
}

// Whether every object of a snapshot can be opened and its datasets agree in length. Only the
// last snapshot can fail this in a file that this code wrote: a process killed during an
// append leaves that one linked but partly written.
bool complete(const H5::H5File& file, const std::string& key) {
  try {
    H5::Group g = file.openGroup("/snapshots/" + key);
    if (!g.attrExists("time") || !g.attrExists("discharge_time")) return false;
    double t = 0;
    g.openAttribute("time").read(H5::PredType::NATIVE_DOUBLE, &t);
    g.openAttribute("discharge_time").read(H5::PredType::NATIVE_DOUBLE, &t);
    const hsize_t n = rows_of(g, "id");
    for (const char* name : {"radius", "position", "velocity", "angular_velocity"}) {
      if (rows_of(g, name) != n) return false;
    }
    if (!g.nameExists("contacts")) return true;
    H5::Group c = g.openGroup("contacts");
    const hsize_t m = rows_of(c, "i");
    for (const char* name : {"j", "force", "normal_force"}) {
      if (rows_of(c, name) != m) return false;
    }
    for (const char* name : {"wall", "torque_i", "torque_j", "point"}) {
      if (c.nameExists(name) && rows_of(c, name) != m) return false;
    }
    return true;
  } catch (const H5::Exception&) {
    return false;
  }
}

using Keys = h5::Keys;

// Snapshot keys in the file, in order of writing (h5::sorted_keys). A last snapshot left
// incomplete by a killed writer is set apart.
Keys snapshot_keys(const H5::H5File& file, const std::string& path) {
  if (!file.nameExists("snapshots")) fail(path, "not a snapshots file: no /snapshots group");
  return h5::keys_checking_last(file.openGroup("snapshots"), path, "/snapshots",
                                [&](const std::string& key) { return complete(file, key); });
}

std::string no_snapshot_message(const std::string& key, const Keys& keys) {
  std::string msg = key == keys.incomplete && !key.empty()
                        ? "snapshot " + key + " is incomplete (its writer was interrupted)"
                        : "no snapshot " + key;
  if (keys.complete.empty()) return msg + " (the file has no snapshots)";
  return msg + " (has " + keys.complete.front() + ".." + keys.complete.back() + ")";
}

}  // namespace

Snapshot read_snapshot_group(const H5::Group& g, const Place& at) {
  Snapshot s;
  s.time = read_double_attribute(g, at, "time");
  s.discharge_time = read_double_attribute(g, at, "discharge_time");
  if (g.attrExists("step")) g.openAttribute("step").read(H5::PredType::NATIVE_INT64, &s.step);
  read_dataset(g, at, "id", H5::PredType::NATIVE_INT64, 1, s.id);
  const auto n = static_cast<long long>(s.id.size());
  read_dataset(g, at, "radius", H5::PredType::NATIVE_DOUBLE, 1, s.radius, n);
  read_dataset(g, at, "position", H5::PredType::NATIVE_DOUBLE, 3, s.position, n);
  read_dataset(g, at, "velocity", H5::PredType::NATIVE_DOUBLE, 3, s.velocity, n);
  read_dataset(g, at, "angular_velocity", H5::PredType::NATIVE_DOUBLE, 3, s.angular_velocity, n);
  if (!g.nameExists("contacts")) return s;

  const Place cat{at.path, at.object + "/contacts"};
  H5::Group c = g.openGroup("contacts");
  s.has_contacts = true;
  std::vector<std::int64_t> ids;
  read_dataset(c, cat, "i", H5::PredType::NATIVE_INT64, 1, ids);
  const auto m = static_cast<long long>(ids.size());
  s.contacts.resize(ids.size());
  for (std::size_t k = 0; k < ids.size(); ++k) s.contacts[k].i = ids[k];
  read_dataset(c, cat, "j", H5::PredType::NATIVE_INT64, 1, ids, m);
  for (std::size_t k = 0; k < ids.size(); ++k) s.contacts[k].j = ids[k];
  // `wall`, `torque_*` and `point` are this code's extras (SPEC.md requires i, j, force and
  // normal_force): a file without them still reads, with the defaults.
  if (c.nameExists("wall")) {
    std::vector<int> wall;
    read_dataset(c, cat, "wall", H5::PredType::NATIVE_INT, 1, wall, m);
    for (std::size_t k = 0; k < wall.size(); ++k) s.contacts[k].wall = wall[k];
  }
  std::vector<Eigen::Vector3d> v;
  const auto column = [&](const char* name, Eigen::Vector3d ContactRecord::*field, bool required) {
    if (!required && !c.nameExists(name)) return;
    read_dataset(c, cat, name, H5::PredType::NATIVE_DOUBLE, 3, v, m);
    for (std::size_t k = 0; k < v.size(); ++k) s.contacts[k].*field = v[k];
  };
  column("force", &ContactRecord::force, true);
  column("normal_force", &ContactRecord::normal_force, true);
  column("torque_i", &ContactRecord::torque_i, false);
  column("torque_j", &ContactRecord::torque_j, false);
  column("point", &ContactRecord::point, false);
  return s;
}

namespace {

Snapshot read_snapshot_from(const H5::H5File& file, const std::string& path,
                            const std::string& key) {
  const Place at{path, "/snapshots/" + key};
  return read_snapshot_group(file.openGroup(at.object), at);
}

}  // namespace

void write_snapshot_group(H5::Group& parent, const std::string& name, const Snapshot& s) {
  const std::size_t n = s.id.size();
  H5::Group g = parent.createGroup(name);
  write_attribute(g, "time", H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, &s.time);
  write_attribute(g, "discharge_time", H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE,
                  &s.discharge_time);
  write_attribute(g, "step", H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, &s.step);
  write_dataset(g, "id", H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, s.id.data(), n, 1);
  write_dataset(g, "radius", H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE,
                s.radius.data(), n, 1);
  write_vectors(g, "position", s.position);
  write_vectors(g, "velocity", s.velocity);
  write_vectors(g, "angular_velocity", s.angular_velocity);
  if (s.has_contacts) write_contacts(g, s.contacts);
}

SnapshotWriter::SnapshotWriter(std::string path) : path_(std::move(path)) {
  h5::quiet();
  try {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    // /snapshots as a compact group in one preallocated object header (see the top).
    h5::create_compact_group(file, path_, "snapshots", kPreallocatedSnapshots);
    file.close();
  } catch (const H5::Exception& e) {
    fail(path_, "cannot create the file: " + describe(e));
  }
}

SnapshotWriter SnapshotWriter::reopen(std::string path, int keep) {
  h5::quiet();
  h5::truncate_records(path, "snapshots", keep, [&](const H5::H5File& file, const std::string& key) {
    return complete(file, key);
  });
  SnapshotWriter w;
  w.path_ = std::move(path);
  w.count_ = keep;
  return w;
}

void SnapshotWriter::append(const Snapshot& s) {
  h5::quiet();
  const std::size_t n = s.id.size();
  if (s.radius.size() != n || s.position.size() != n || s.velocity.size() != n ||
      s.angular_velocity.size() != n) {
    fail(path_, "snapshot with arrays of unequal length (id " + std::to_string(n) + ", radius " +
                    std::to_string(s.radius.size()) + ", position " +
                    std::to_string(s.position.size()) + ", velocity " +
                    std::to_string(s.velocity.size()) + ", angular_velocity " +
                    std::to_string(s.angular_velocity.size()) + ")");
  }
  const std::string key = key_of(count_);
  // An upper bound of what the append writes: the arrays, a tenth more for HDF5's chunk and
  // object headers, and 32 kB for the group.
  const std::uintmax_t raw = n * (2 * sizeof(std::int64_t) + 9 * sizeof(double)) +
                             s.contacts.size() * (2 * sizeof(std::int64_t) + sizeof(std::int32_t) +
                                                  18 * sizeof(double));
  h5::ensure_room(path_, raw + raw / 10 + (32u << 10));
  H5::H5File file = open_file(path_, H5F_ACC_RDWR);
  try {
    H5::Group snapshots = file.openGroup("snapshots");
    write_snapshot_group(snapshots, key, s);
    // Until here the new metadata may sit in HDF5's cache; after this every byte of the
    // snapshot has been handed to the OS, which keeps it if this process is killed.
    file.flush(H5F_SCOPE_GLOBAL);
    file.close();
  } catch (const H5::Exception& e) {
    const std::string what = describe(e);
    // Best effort: drop the partial group so that the next append can reuse the key.
    try {
      if (file.getId() >= 0 && file.nameExists("/snapshots/" + key)) {
        file.unlink("/snapshots/" + key);
      }
      file.close();
    } catch (const H5::Exception&) {
    }
    fail(path_, "cannot append snapshot " + key + ": " + what);
  }
  ++count_;
}

std::vector<SnapshotInfo> list_snapshots(const std::string& path) {
  h5::quiet();
  H5::H5File file = open_file(path, H5F_ACC_RDONLY);
  try {
    std::vector<SnapshotInfo> out;
    for (std::string& key : snapshot_keys(file, path).complete) {
      const Place at{path, "/snapshots/" + key};
      H5::Group g = file.openGroup(at.object);
      SnapshotInfo info;
      info.time = read_double_attribute(g, at, "time");
      info.discharge_time = read_double_attribute(g, at, "discharge_time");
      info.key = std::move(key);
      out.push_back(std::move(info));
    }
    return out;
  } catch (const H5::Exception& e) {
    fail(path, "cannot list snapshots: " + describe(e));
  }
}

Snapshot read_snapshot(const std::string& path, const std::string& key) {
  h5::quiet();
  H5::H5File file = open_file(path, H5F_ACC_RDONLY);
  try {
    const Keys keys = snapshot_keys(file, path);
    if (!valid_key(key) ||
        std::find(keys.complete.begin(), keys.complete.end(), key) == keys.complete.end()) {
      fail(path, no_snapshot_message(key, keys));
    }
    return read_snapshot_from(file, path, key);
  } catch (const H5::Exception& e) {
    fail(path, "cannot read snapshot " + key + ": " + describe(e));
  }
}

std::vector<ParticleInit> read_particles_from_snapshot(const std::string& path,
                                                       const std::string& which) {
  h5::quiet();
  const std::vector<SnapshotInfo> infos = list_snapshots(path);
  if (infos.empty()) fail(path, "no snapshots in the file (wanted \"" + which + "\")");
  std::string key;
  if (which.empty() || which == "last") {
    key = infos.back().key;
  } else if (which == "first") {
    key = infos.front().key;
  } else if (which.rfind("t=", 0) == 0) {
    const std::string number = which.substr(2);
    char* end = nullptr;
    const double t = std::strtod(number.c_str(), &end);
    if (number.empty() || end != number.c_str() + number.size() || !std::isfinite(t)) {
      fail(path, "bad snapshot choice \"" + which + "\": expected t=NUMBER");
    }
    // Nearest in time; on a tie the earlier snapshot.
    const auto nearest = std::min_element(infos.begin(), infos.end(),
                                          [t](const SnapshotInfo& a, const SnapshotInfo& b) {
                                            return std::abs(a.time - t) < std::abs(b.time - t);
                                          });
    key = nearest->key;
  } else {
    key = which;
  }
  const Snapshot s = read_snapshot(path, key);
  std::vector<ParticleInit> out(s.id.size());
  for (std::size_t k = 0; k < out.size(); ++k) {
    ParticleInit& p = out[k];
    p.position = {s.position[k].x(), s.position[k].y(), s.position[k].z()};
    p.diameter = 2 * s.radius[k];
    p.velocity = {s.velocity[k].x(), s.velocity[k].y(), s.velocity[k].z()};
    p.angular_velocity = {s.angular_velocity[k].x(), s.angular_velocity[k].y(),
                          s.angular_velocity[k].z()};
    p.id = s.id[k];
  }
  return out;
}

}  // namespace hopper
