// Small helpers shared by the HDF5 files of a run directory (snapshots.h5, fields.h5): errors
// that name the file, waiting for another's lock, a crash-safe compact group, keys.
//
// Why compact groups and open-append-close: see the top of snapshot_h5.cpp.
#pragma once

#include <H5Cpp.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace hopper::h5 {

// Longest wait for another open of a file (in this process or another) to release its lock:
// 10 s (the fault tests shorten it with HOPPER_TEST_BUSY_WAIT_MS).
std::chrono::milliseconds busy_wait();

[[noreturn]] void fail(const std::string& path, const std::string& what);

// The innermost few descriptions on this thread's HDF5 error stack, innermost first. Must be
// called right after the failing call: the next HDF5 call (a destructor closing an object
// included) clears the stack.
std::string error_stack();
// Whether this thread's HDF5 error stack says that another open of the file holds it (by the
// errors' codes: another process's lock, or an open in this process). Call right after the
// failing call, as error_stack.
bool lock_contention();
std::string describe(const H5::Exception& e);

// HDF5 prints every error to stderr by default; errors are reported by exception here. The
// setting belongs to the calling thread's error stack (the library is built thread-safe), so
// each entry point calls this.
void quiet();

// Opens an existing file, waiting up to busy_wait() while another open of it holds a
// conflicting lock. Throws IoError naming the file (and, when it stayed locked, saying so).
H5::H5File open_file(const std::string& path, unsigned flags);

// Before an append of about `bytes` to the file at `path`: throws IoError naming it when they
// would not fit, so that the write never fails half way inside HDF5 (whose close after a
// failed write crashed, HDF5 1.10): when the disk holding it would keep less than
// kMinFreeBytes free, or the file would pass the process's file size limit (ulimit -f). The
// message says how much is free and what to do. `bytes` is an upper bound the caller
// estimates from the arrays it writes.
constexpr std::uintmax_t kMinFreeBytes = 64ull << 20;
void ensure_room(const std::string& path, std::uintmax_t bytes);

// Creates `name` in `file` as a compact group whose one object header is preallocated for
// `links` links: appending a link then fills a free slot in place (crash safety, see
// snapshot_h5.cpp). Throws std::runtime_error naming the file.
void create_compact_group(const H5::H5File& file, const std::string& path, const char* name,
                          unsigned links);

// "000003": the key of the index-th group written.
std::string key_of(int index);

// The names of the links in `g`, in order of writing for keys made by key_of: by length, then
// by name. Throws std::runtime_error naming the file and `where`.
std::vector<std::string> sorted_keys(const H5::Group& g, const std::string& path,
                                     const std::string& where);

// The keys of a group of records appended one by one (snapshots, frames), in order of writing,
// with the last set apart when `is_complete` says a killed writer left it part-written.
struct Keys {
  std::vector<std::string> complete;  // in order of writing
  std::string incomplete;             // the last key, when its record is not complete
};
Keys keys_checking_last(const H5::Group& g, const std::string& path, const std::string& where,
                        const std::function<bool(const std::string&)>& is_complete);

// Keeps the first `keep` records of the group at `where` ("snapshots") of the file at `path`, in
// order of writing, and unlinks the rest (a resumed run's files, cut back to its checkpoint; a
// partly written last record goes too). Throws std::runtime_error naming the file when it holds
// fewer than `keep` complete records.
void truncate_records(const std::string& path, const std::string& where, int keep,
                      const std::function<bool(const H5::H5File&, const std::string&)>& is_complete);

// Whether a key names a direct child (no '/', not "." or "..").
bool valid_key(const std::string& key);

// Scalar attributes.
void write_attribute(H5::H5Object& o, const char* name, const H5::PredType& file_type,
                     const H5::PredType& mem_type, const void* value);
void write_double_attribute(H5::H5Object& o, const char* name, double value);
void write_int_attribute(H5::H5Object& o, const char* name, long long value);
// A variable-length UTF-8 string (h5py reads it as str).
void write_string_attribute(H5::H5Object& o, const char* name, const std::string& value);
// Throw std::runtime_error "PATH: OBJECT has no attribute NAME" when it is missing.
double read_double_attribute(const H5::H5Object& o, const std::string& path,
                             const std::string& object, const char* name);
long long read_int_attribute(const H5::H5Object& o, const std::string& path,
                             const std::string& object, const char* name);
std::string read_string_attribute(const H5::H5Object& o, const std::string& path,
                                  const std::string& object, const char* name);

}  // namespace hopper::h5
