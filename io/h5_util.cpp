#include "io/h5_util.hpp"

#include <sys/resource.h>

#include <cstdlib>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "scene/failure.hpp"

namespace hopper::h5 {

void fail(const std::string& path, const std::string& what) {
  throw IoError(path + ": " + what);
}

std::string error_stack() {
  struct Acc {
    std::string text;
    int count = 0;
  } acc;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto& a = *static_cast<Acc*>(data);
        if (a.count < 3 && e->desc != nullptr && *e->desc != '\0') {
          if (!a.text.empty()) a.text += "; ";
          a.text += e->desc;
          ++a.count;
        }
        return 0;
      },
      &acc);
  return acc.text;
}

bool lock_contention() {
  // Another process's lock: H5E_CANTLOCKFILE (from the file driver's flock). An open of the same
  // file in this process: HDF5 refuses it itself, before the file driver is asked, so the
  // innermost error is the file layer's H5E_CANTOPENFILE and no driver error is on the stack
  // (a file that cannot be opened at all, e.g. for permissions, has the driver's error).
  struct Seen {
    bool lock = false, driver = false, innermost_cantopen = false;
    int count = 0;
  } seen;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto& s = *static_cast<Seen*>(data);
        if (e->min_num == H5E_CANTLOCKFILE) s.lock = true;
        if (e->maj_num == H5E_VFL) s.driver = true;
        if (s.count++ == 0) {
          s.innermost_cantopen = e->maj_num == H5E_FILE && e->min_num == H5E_CANTOPENFILE;
        }
        return 0;
      },
      &seen);
  return seen.lock || (seen.innermost_cantopen && !seen.driver);
}

std::string describe(const H5::Exception& e) {
  std::string msg = e.getFuncName();
  if (!msg.empty()) msg += ": ";
  return msg + e.getDetailMsg();
}

void quiet() { H5::Exception::dontPrint(); }

std::chrono::milliseconds busy_wait() {
  static const std::chrono::milliseconds wait = [] {
    const char* v = std::getenv("HOPPER_TEST_BUSY_WAIT_MS");
    const long ms = v ? std::strtol(v, nullptr, 10) : 0;
    return std::chrono::milliseconds(ms > 0 ? ms : 10000);
  }();
  return wait;
}

namespace {
std::string seconds_text(std::chrono::milliseconds ms) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", static_cast<double>(ms.count()) / 1000.0);
  return buf;
}
}  // namespace

void ensure_room(const std::string& path, std::uintmax_t bytes) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path p(path);
  const std::uintmax_t now = fs::exists(p, ec) ? fs::file_size(p, ec) : 0;
  rlimit lim{};
  if (::getrlimit(RLIMIT_FSIZE, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY &&
      now + bytes > static_cast<std::uintmax_t>(lim.rlim_cur)) {
    fail(path, "the next write (about " + std::to_string(bytes) + " bytes onto " +
                   std::to_string(now) + ") would pass this process's file size limit of " +
                   std::to_string(lim.rlim_cur) + " bytes (ulimit -f), as good as a full disk for it: raise the limit or make " +
                   "room, then resume the run (hopper resume)");
  }
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  const fs::space_info room = fs::space(dir, ec);
  if (!ec && room.available < bytes + kMinFreeBytes) {
    fail(path, "the disk holding it has " + std::to_string(room.available >> 20) +
                   " MiB free, and the next write needs about " +
                   std::to_string((bytes >> 20) + 1) + " MiB with a margin of " +
                   std::to_string(kMinFreeBytes >> 20) + " MiB kept free: make room, then " +
                   "resume the run (hopper resume)");
  }
}

H5::H5File open_file(const std::string& path, unsigned flags) {
  const char* purpose = flags == H5F_ACC_RDONLY ? "reading" : "writing";
  if (!std::filesystem::exists(path))
    fail(path, std::string("cannot open for ") + purpose + ": no such file");
  const auto wait = busy_wait();
  const auto deadline = std::chrono::steady_clock::now() + wait;
  auto pause = std::chrono::milliseconds(1);
  for (;;) {
    try {
      return H5::H5File(path, flags);
    } catch (const H5::Exception& e) {
      const bool busy = lock_contention();
      const std::string stack = error_stack();
      if (busy && std::chrono::steady_clock::now() > deadline) {
        fail(path, std::string("cannot open for ") + purpose + ": another program has held it "
                       "open for more than " + seconds_text(wait) + " s (a reader such as h5py: close it, or open it with "
                       "h5py.File(path, 'r', locking=False))");
      }
      if (!busy) {
        fail(path, std::string("cannot open for ") + purpose + ": " +
                       (stack.empty() ? describe(e) : stack));
      }
    }
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::milliseconds(50));
  }
}

void create_compact_group(const H5::H5File& file, const std::string& path, const char* name,
                          unsigned links) {
  constexpr unsigned kMaxCompactLinks = 65535;  // the format's limit; dense storage above
  const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
  H5Pset_link_creation_order(gcpl, H5P_CRT_ORDER_TRACKED);  // selects the compact format
  H5Pset_link_phase_change(gcpl, kMaxCompactLinks, kMaxCompactLinks);
  H5Pset_est_link_info(gcpl, links, 6);
  const hid_t g = H5Gcreate2(file.getId(), name, H5P_DEFAULT, gcpl, H5P_DEFAULT);
  H5Pclose(gcpl);
  if (g < 0) fail(path, std::string("cannot create /") + name + ": " + error_stack());
  H5Gclose(g);
}

void truncate_records(const std::string& path, const std::string& where, int keep,
                      const std::function<bool(const H5::H5File&, const std::string&)>& is_complete) {
  H5::H5File file = open_file(path, H5F_ACC_RDWR);
  try {
    if (!file.nameExists(where)) fail(path, "no /" + where + " group");
    H5::Group g = file.openGroup(where);
    const Keys keys = keys_checking_last(g, path, "/" + where, [&](const std::string& key) {
      return is_complete(file, key);
    });
    if (static_cast<int>(keys.complete.size()) < keep) {
      fail(path, "holds " + std::to_string(keys.complete.size()) + " complete records in /" +
                     where + ", fewer than the " + std::to_string(keep) +
                     " the checkpoint was taken after");
    }
    for (std::size_t k = static_cast<std::size_t>(keep); k < keys.complete.size(); ++k) {
      g.unlink(keys.complete[k]);
    }
    if (!keys.incomplete.empty()) g.unlink(keys.incomplete);
    g.close();
    file.flush(H5F_SCOPE_GLOBAL);
    file.close();
  } catch (const H5::Exception& e) {
    fail(path, "cannot cut /" + where + " back to " + std::to_string(keep) + " records: " +
                   describe(e));
  }
}

std::string key_of(int index) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", index);
  return buf;
}

std::vector<std::string> sorted_keys(const H5::Group& g, const std::string& path,
                                     const std::string& where) {
  std::vector<std::string> keys;
  // One pass over the links: getObjnameByIdx would build the sorted table of all links anew
  // for each index.
  const herr_t status = H5Literate(
      g.getId(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->emplace_back(name);
        return 0;
      },
      &keys);
  if (status < 0) fail(path, "cannot list " + where + ": " + error_stack());
  // Keys are zero-padded counts, so that is name order, except that a count past 999999 has
  // more digits: order by length first.
  std::sort(keys.begin(), keys.end(), [](const std::string& a, const std::string& b) {
    return a.size() != b.size() ? a.size() < b.size() : a < b;
  });
  return keys;
}

bool valid_key(const std::string& key) {
  return !key.empty() && key.find('/') == std::string::npos && key != "." && key != "..";
}

void write_attribute(H5::H5Object& o, const char* name, const H5::PredType& file_type,
                     const H5::PredType& mem_type, const void* value) {
  H5::Attribute a = o.createAttribute(name, file_type, H5::DataSpace(H5S_SCALAR));
  a.write(mem_type, value);
}

void write_double_attribute(H5::H5Object& o, const char* name, double value) {
  write_attribute(o, name, H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, &value);
}

void write_int_attribute(H5::H5Object& o, const char* name, long long value) {
  write_attribute(o, name, H5::PredType::STD_I64LE, H5::PredType::NATIVE_LLONG, &value);
}

void write_string_attribute(H5::H5Object& o, const char* name, const std::string& value) {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  type.setCset(H5T_CSET_UTF8);
  H5::Attribute a = o.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, H5std_string(value));
}

namespace {
H5::Attribute open_attribute(const H5::H5Object& o, const std::string& path,
                             const std::string& object, const char* name) {
  if (!o.attrExists(name)) fail(path, object + " has no attribute " + name);
  return o.openAttribute(name);
}
}  // namespace

double read_double_attribute(const H5::H5Object& o, const std::string& path,
                             const std::string& object, const char* name) {
  double v = 0;
  open_attribute(o, path, object, name).read(H5::PredType::NATIVE_DOUBLE, &v);
  return v;
}

long long read_int_attribute(const H5::H5Object& o, const std::string& path,
                             const std::string& object, const char* name) {
  long long v = 0;
  open_attribute(o, path, object, name).read(H5::PredType::NATIVE_LLONG, &v);
  return v;
}

std::string read_string_attribute(const H5::H5Object& o, const std::string& path,
                                  const std::string& object, const char* name) {
  H5::Attribute a = open_attribute(o, path, object, name);
  if (a.getTypeClass() != H5T_STRING) fail(path, object + " attribute " + name + " is not text");
  H5std_string v;
  a.read(a.getStrType(), v);
  return v;
}

Keys keys_checking_last(const H5::Group& g, const std::string& path, const std::string& where,
                        const std::function<bool(const std::string&)>& is_complete) {
  Keys keys;
  keys.complete = sorted_keys(g, path, where);
  if (!keys.complete.empty() && !is_complete(keys.complete.back())) {
    keys.incomplete = std::move(keys.complete.back());
    keys.complete.pop_back();
  }
  return keys;
}

}  // namespace hopper::h5
