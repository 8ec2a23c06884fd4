// snapshots.h5: the stored particle states of a run (SPEC.md, "A run directory").
//
// Layout: /snapshots/NNNNNN/ (6 digits, in order of writing) with attributes `time`,
// `discharge_time` (and `step`); datasets `id` (N, int64), `radius` (N), `position`,
// `velocity`, `angular_velocity` (N x 3); with contacts: `contacts/i`, `contacts/j` (M, int64,
// j = -1 for a wall), `contacts/force`, `contacts/normal_force` (M x 3, on i) and the extras
// `contacts/wall` (M, int32), `contacts/torque_i`, `contacts/torque_j`, `contacts/point` (M x 3).
//
// Crash safety: the file is opened, one snapshot is appended and the file is closed again, so
// that a process killed between writes leaves every earlier snapshot readable. A process killed
// during an append loses at most that snapshot: /snapshots is laid out so that an append does
// not rewrite what earlier ones wrote (for the first 4096 snapshots; see snapshot_h5.cpp), and
// a last snapshot left partly written is not listed (read_snapshot says it is incomplete).
//
// Concurrent access: HDF5 locks an open file, so a reader and the writer (in this process or
// another) can find it busy; every function here then waits, up to 10 s, rather than fail.
#pragma once

#include <string>
#include <vector>

#include "scene/scene.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

class SnapshotWriter {
 public:
  // Creates (truncates) the file.
  explicit SnapshotWriter(std::string path);
  // Continues an existing file after its first `keep` snapshots, the others removed (a resumed
  // run). Throws std::runtime_error naming the file when it has fewer.
  static SnapshotWriter reopen(std::string path, int keep);
  // Appends one snapshot as the next /snapshots/NNNNNN group; opens and closes the file.
  void append(const Snapshot& s);
  int count() const { return count_; }
  const std::string& path() const { return path_; }

 private:
  SnapshotWriter() = default;
  std::string path_;
  int count_ = 0;
};

struct SnapshotInfo {
  std::string key;  // "000003"
  double time = 0;
  double discharge_time = 0;
};

// Lists the snapshots in a file, in key order (an incomplete last one left out). A file that
// SnapshotWriter created but never appended to lists empty. Throws std::runtime_error naming the
// file when it is missing or not a snapshots file.
std::vector<SnapshotInfo> list_snapshots(const std::string& path);
// Reads one snapshot by key ("000003"). Throws std::runtime_error naming the file and key.
Snapshot read_snapshot(const std::string& path, const std::string& key);

// For `particles.file` pointing at a snapshots.h5: the particles of the snapshot chosen by
// `which`: "" or "last" = the last one; "first"; a 6-digit key "000003"; or "t=12.5", the one
// whose `time` is nearest 12.5. Velocities and spins are kept. Throws std::runtime_error with a
// message naming the file and what was not found.
std::vector<ParticleInit> read_particles_from_snapshot(const std::string& path,
                                                       const std::string& which);

}  // namespace hopper
