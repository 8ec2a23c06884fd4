#include "io/checkpoint_h5.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <H5Cpp.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <thread>

#include "io/h5_util.hpp"
#include "io/snapshot_group.hpp"
#include "scene/failure.hpp"

namespace hopper {
namespace {

using h5::describe;
using h5::fail;

constexpr long long kFormat = 1;
constexpr int kForceValues = 10;  // ContactForce: force 3, normal 1, torque_i 3, torque_j 3
constexpr hsize_t kSlots = ContactHistory::kSlots;

const H5::PredType& f64() { return H5::PredType::IEEE_F64LE; }
const H5::PredType& mem_f64() { return H5::PredType::NATIVE_DOUBLE; }

std::vector<double> history_slots(const std::vector<ContactHistory>& h) {
  std::vector<double> out(h.size() * kSlots);
  for (std::size_t k = 0; k < h.size(); ++k) h[k].to_slots(out.data() + k * kSlots);
  return out;
}

std::vector<ContactHistory> histories(const std::vector<double>& slots) {
  std::vector<ContactHistory> out(slots.size() / kSlots);
  for (std::size_t k = 0; k < out.size(); ++k) out[k].from_slots(slots.data() + k * kSlots);
  return out;
}

std::vector<double> force_values(const std::vector<ContactForce>& f) {
  std::vector<double> out;
  out.reserve(f.size() * kForceValues);
  for (const ContactForce& c : f) {
    for (int a = 0; a < 3; ++a) out.push_back(c.force[a]);
    out.push_back(c.normal);
    for (int a = 0; a < 3; ++a) out.push_back(c.torque_i[a]);
    for (int a = 0; a < 3; ++a) out.push_back(c.torque_j[a]);
  }
  return out;
}

std::vector<ContactForce> forces(const std::vector<double>& v) {
  std::vector<ContactForce> out(v.size() / kForceValues);
  for (std::size_t k = 0; k < out.size(); ++k) {
    const double* p = v.data() + k * kForceValues;
    out[k].force = Vec3(p[0], p[1], p[2]);
    out[k].normal = p[3];
    out[k].torque_i = Vec3(p[4], p[5], p[6]);
    out[k].torque_j = Vec3(p[7], p[8], p[9]);
  }
  return out;
}

// A flat array read as rows of `cols` (written as a 2-d dataset of that many columns).
void read_rows(const H5::Group& g, const Place& at, const char* name, hsize_t cols,
               std::vector<double>& out) {
  const std::string where = at.object + "/" + name;
  if (!g.nameExists(name)) fail(at.path, "missing dataset " + where);
  H5::DataSet ds = g.openDataSet(name);
  H5::DataSpace space = ds.getSpace();
  hsize_t dims[2] = {0, 0};
  if (space.getSimpleExtentNdims() != 2) fail(at.path, where + " is not 2-d");
  space.getSimpleExtentDims(dims);
  if (dims[1] != cols) fail(at.path, where + " has " + std::to_string(dims[1]) + " columns");
  out.resize(dims[0] * cols);
  if (dims[0] > 0) ds.read(out.data(), mem_f64());
}

void write_scalars(H5::Group& g, const SimulationState& s) {
  h5::write_double_attribute(g, "time", s.time);
  h5::write_int_attribute(g, "steps", s.steps);
  h5::write_int_attribute(g, "discharged", s.discharged);
  h5::write_int_attribute(g, "orifice_open", s.orifice_open ? 1 : 0);
  h5::write_double_attribute(g, "opened_at", s.opened_at);
  h5::write_int_attribute(g, "need_rebuild", s.need_rebuild ? 1 : 0);
  h5::write_double_attribute(g, "r_min", s.r_min);
  h5::write_double_attribute(g, "r_max", s.r_max);
  h5::write_double_attribute(g, "energy_floor", s.energy_floor);
  h5::write_double_attribute(g, "energy_tolerance", s.energy_tolerance);
  h5::write_double_attribute(g, "removed_energy", s.removed_energy);
  h5::write_int_attribute(g, "next_energy_check", s.next_energy_check);
  h5::write_double_attribute(g, "skin", s.skin);
  h5::write_int_attribute(g, "builds", s.builds);
}

void read_scalars(const H5::Group& g, const std::string& path, SimulationState& s) {
  const auto d = [&](const char* name) { return h5::read_double_attribute(g, path, "/sim", name); };
  const auto i = [&](const char* name) { return h5::read_int_attribute(g, path, "/sim", name); };
  s.time = d("time");
  s.steps = i("steps");
  s.discharged = i("discharged");
  s.orifice_open = i("orifice_open") != 0;
  s.opened_at = d("opened_at");
  s.need_rebuild = i("need_rebuild") != 0;
  s.r_min = d("r_min");
  s.r_max = d("r_max");
  s.energy_floor = d("energy_floor");
  s.energy_tolerance = d("energy_tolerance");
  s.removed_energy = d("removed_energy");
  s.next_energy_check = i("next_energy_check");
  s.skin = d("skin");
  s.builds = i("builds");
}

void write_sim(H5::H5File& file, const SimulationState& s) {
  H5::Group g = file.createGroup("sim");
  write_scalars(g, s);
  const hsize_t n = s.id.size();
  write_dataset(g, "id", H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, s.id.data(), n, 1);
  write_dataset(g, "radius", f64(), mem_f64(), s.radius.data(), n, 1);
  write_vectors(g, "position", s.x);
  write_vectors(g, "velocity", s.v);
  write_vectors(g, "angular_velocity", s.w);
  write_vectors(g, "force", s.f);
  write_vectors(g, "torque", s.t);
  write_vectors(g, "list_positions", s.x_ref);
  write_dataset(g, "list_start", H5::PredType::STD_U32LE, H5::PredType::NATIVE_UINT32,
                s.start.data(), s.start.size(), 1);
  write_dataset(g, "list_j", H5::PredType::STD_U32LE, H5::PredType::NATIVE_UINT32, s.j.data(),
                s.j.size(), 1);
  write_dataset(g, "list_touching", H5::PredType::STD_U8LE, H5::PredType::NATIVE_UINT8,
                s.touching.data(), s.touching.size(), 1);
  const std::vector<double> lh = history_slots(s.history);
  write_dataset(g, "list_history", f64(), mem_f64(), lh.data(), s.history.size(), kSlots);
  const std::vector<double> wh = history_slots(s.wall_history);
  write_dataset(g, "wall_history", f64(), mem_f64(), wh.data(), s.wall_history.size(), kSlots);
  const std::vector<double> wf = force_values(s.wall_force);
  write_dataset(g, "wall_force", f64(), mem_f64(), wf.data(), s.wall_force.size(), kForceValues);
  write_dataset(g, "wall_touching", H5::PredType::STD_U8LE, H5::PredType::NATIVE_UINT8,
                s.wall_touching.data(), s.wall_touching.size(), 1);
  std::vector<std::uint32_t> near, near_start{0};
  for (const std::vector<std::uint32_t>& w : s.wall_near) {
    near.insert(near.end(), w.begin(), w.end());
    near_start.push_back(static_cast<std::uint32_t>(near.size()));
  }
  write_dataset(g, "wall_near", H5::PredType::STD_U32LE, H5::PredType::NATIVE_UINT32,
                near.data(), near.size(), 1);
  write_dataset(g, "wall_near_start", H5::PredType::STD_U32LE, H5::PredType::NATIVE_UINT32,
                near_start.data(), near_start.size(), 1);
}

SimulationState read_sim(const H5::H5File& file, const std::string& path) {
  if (!file.nameExists("sim")) fail(path, "not a checkpoint: no /sim group");
  const H5::Group g = file.openGroup("sim");
  const Place at{path, "/sim"};
  SimulationState s;
  read_scalars(g, path, s);
  read_dataset(g, at, "id", H5::PredType::NATIVE_INT64, 1, s.id);
  const auto n = static_cast<long long>(s.id.size());
  read_dataset(g, at, "radius", mem_f64(), 1, s.radius, n);
  read_dataset(g, at, "position", mem_f64(), 3, s.x, n);
  read_dataset(g, at, "velocity", mem_f64(), 3, s.v, n);
  read_dataset(g, at, "angular_velocity", mem_f64(), 3, s.w, n);
  read_dataset(g, at, "force", mem_f64(), 3, s.f, n);
  read_dataset(g, at, "torque", mem_f64(), 3, s.t, n);
  read_dataset(g, at, "list_positions", mem_f64(), 3, s.x_ref, n);
  read_dataset(g, at, "list_start", H5::PredType::NATIVE_UINT32, 1, s.start, n + 1);
  read_dataset(g, at, "list_j", H5::PredType::NATIVE_UINT32, 1, s.j);
  const auto e = static_cast<long long>(s.j.size());
  read_dataset(g, at, "list_touching", H5::PredType::NATIVE_UINT8, 1, s.touching, e);
  std::vector<double> v;
  read_rows(g, at, "list_history", kSlots, v);
  s.history = histories(v);
  read_rows(g, at, "wall_history", kSlots, v);
  s.wall_history = histories(v);
  read_rows(g, at, "wall_force", kForceValues, v);
  s.wall_force = forces(v);
  read_dataset(g, at, "wall_touching", H5::PredType::NATIVE_UINT8, 1, s.wall_touching);
  std::vector<std::uint32_t> near, near_start;
  read_dataset(g, at, "wall_near", H5::PredType::NATIVE_UINT32, 1, near);
  read_dataset(g, at, "wall_near_start", H5::PredType::NATIVE_UINT32, 1, near_start);
  for (std::size_t w = 0; w + 1 < near_start.size(); ++w) {
    if (near_start[w + 1] < near_start[w] || near_start[w + 1] > near.size()) {
      fail(path, "/sim/wall_near_start is not a list of starts");
    }
    s.wall_near.emplace_back(near.begin() + near_start[w], near.begin() + near_start[w + 1]);
  }
  return s;
}

// fsync of a file or directory by path; an error names it.
void sync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) fail(path, std::string("cannot open to flush it to the disk: ") + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) fail(path, std::string("cannot flush to the disk: ") + std::strerror(err));
}

// Test hook: HOPPER_TEST_CHECKPOINT_PAUSE_MS makes the writer wait that long half way through
// each checkpoint (half of its bytes in checkpoint.h5.writing), so that a test can kill the
// process in the middle of a checkpoint write.
void test_pause() {
  static const long ms = [] {
    const char* v = std::getenv("HOPPER_TEST_CHECKPOINT_PAUSE_MS");
    return v ? std::strtol(v, nullptr, 10) : 0L;
  }();
  if (ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(ms));
}

}  // namespace

std::int64_t Checkpoint::integer(const std::string& key) const {
  const auto it = integers.find(key);
  if (it == integers.end()) throw IoError("checkpoint: no integer \"" + key + "\"");
  return it->second;
}

double Checkpoint::number(const std::string& key) const {
  const auto it = numbers.find(key);
  if (it == numbers.end()) throw IoError("checkpoint: no number \"" + key + "\"");
  return it->second;
}

namespace {

// The whole file made in memory (HDF5's core driver, no backing store): a checkpoint is written
// whole, and a write that fails (a full disk) then fails in plain write(2), never inside HDF5,
// whose close after a failed write crashed (HDF5 1.10, H5F__close).
std::vector<unsigned char> checkpoint_image(const std::string& path, const Checkpoint& c) {
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_core(fapl, 1 << 20, /*backing_store=*/0);
  H5::FileAccPropList access(fapl);
  H5Pclose(fapl);
  // A name of its own: HDF5 refuses a second open file of the same name (two runs of the service
  // checkpointing at once). Nothing is written under it.
  static std::atomic<unsigned long> made{0};
  const std::string name = path + ".in-memory-" + std::to_string(made++);
  H5::H5File file(name, H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, access);
  h5::write_int_attribute(file, "format", kFormat);
  h5::write_string_attribute(file, "scene", c.scene);
  write_sim(file, c.sim);
  H5::Group ints = file.createGroup("integers");
  for (const auto& [key, value] : c.integers) h5::write_int_attribute(ints, key.c_str(), value);
  H5::Group nums = file.createGroup("numbers");
  for (const auto& [key, value] : c.numbers) h5::write_double_attribute(nums, key.c_str(), value);
  H5::Group samples = file.createGroup("samples");
  for (std::size_t k = 0; k < c.samples.size(); ++k) {
    write_snapshot_group(samples, h5::key_of(static_cast<int>(k)), *c.samples[k]);
  }
  ints.close();
  nums.close();
  samples.close();
  file.flush(H5F_SCOPE_GLOBAL);
  const ssize_t size = H5Fget_file_image(file.getId(), nullptr, 0);
  if (size <= 0) throw H5::FileIException("H5Fget_file_image", "cannot size the file image");
  std::vector<unsigned char> image(static_cast<std::size_t>(size));
  if (H5Fget_file_image(file.getId(), image.data(), image.size()) != size) {
    throw H5::FileIException("H5Fget_file_image", "cannot copy the file image");
  }
  file.close();
  return image;
}

// What a failed write(2) means for the user.
std::string write_error(int err) {
  std::string m = std::strerror(err);
  if (err == ENOSPC || err == EFBIG || err == EDQUOT) {
    m += " (the disk is full, or a quota or file size limit is reached: make room, then "
         "resume the run)";
  }
  return m;
}

}  // namespace

void write_checkpoint(const std::string& path, const Checkpoint& c) {
  namespace fs = std::filesystem;
  h5::quiet();
  std::vector<unsigned char> image;
  try {
    image = checkpoint_image(path, c);
  } catch (const H5::Exception& e) {
    fail(path, "cannot make the checkpoint: " + describe(e));
  }
  // Into PATH.writing, flushed to the disk, then renamed over PATH: a kill or a failure at any
  // moment leaves the previous checkpoint whole.
  const std::string writing = path + ".writing";
  const int fd = ::open(writing.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, "cannot write the checkpoint: " + write_error(errno));
  const auto give_up = [&](int err) {
    ::close(fd);
    std::error_code ec;
    fs::remove(writing, ec);
    fail(path, "cannot write the checkpoint: " + write_error(err));
  };
  std::size_t done = 0;
  bool paused = false;
  while (done < image.size()) {
    // The test hook waits half way through.
    const std::size_t half = image.size() / 2;
    const std::size_t upto = !paused && done < half ? half : image.size();
    const ssize_t n = ::write(fd, image.data() + done, upto - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      give_up(errno);
      return;
    }
    done += static_cast<std::size_t>(n);
    if (!paused && done >= half) {
      paused = true;
      test_pause();
    }
  }
  if (::fsync(fd) != 0) give_up(errno);
  if (::close(fd) != 0) {
    const int err = errno;
    std::error_code ec;
    fs::remove(writing, ec);
    fail(path, "cannot write the checkpoint: " + write_error(err));
  }
  std::error_code ec;
  fs::rename(writing, path, ec);
  if (ec) fail(path, "cannot put the checkpoint in place: " + ec.message());
  const fs::path dir = fs::path(path).parent_path();
  sync_path(dir.empty() ? "." : dir.string(), true);
}

Checkpoint read_checkpoint(const std::string& path) {
  h5::quiet();
  if (!std::filesystem::exists(path)) fail(path, "no checkpoint (the run kept none yet)");
  H5::H5File file = h5::open_file(path, H5F_ACC_RDONLY);
  Checkpoint c;
  try {
    const long long format = h5::read_int_attribute(file, path, "/", "format");
    if (format != kFormat) {
      fail(path, "checkpoint format " + std::to_string(format) + ", this hopper reads " +
                     std::to_string(kFormat));
    }
    c.scene = h5::read_string_attribute(file, path, "/", "scene");
    c.sim = read_sim(file, path);
    const auto each_attribute = [&](const char* group, auto&& take) {
      if (!file.nameExists(group)) fail(path, std::string("not a checkpoint: no /") + group);
      H5::Group g = file.openGroup(group);
      for (int a = 0; a < g.getNumAttrs(); ++a) take(g, g.openAttribute(static_cast<unsigned>(a)).getName());
    };
    each_attribute("integers", [&](const H5::Group& g, const std::string& name) {
      c.integers[name] = h5::read_int_attribute(g, path, "/integers", name.c_str());
    });
    each_attribute("numbers", [&](const H5::Group& g, const std::string& name) {
      c.numbers[name] = h5::read_double_attribute(g, path, "/numbers", name.c_str());
    });
    if (file.nameExists("samples")) {
      const H5::Group s = file.openGroup("samples");
      for (const std::string& key : h5::sorted_keys(s, path, "/samples")) {
        c.samples.push_back(std::make_shared<const Snapshot>(
            read_snapshot_group(s.openGroup(key), Place{path, "/samples/" + key})));
      }
    }
  } catch (const H5::Exception& e) {
    fail(path, "cannot read the checkpoint: " + describe(e));
  }
  return c;
}

}  // namespace hopper
