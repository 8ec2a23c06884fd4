// checkpoint.h5: what a run needs to continue exactly where it was (`hopper resume`, SPEC.md):
// the simulation's whole state (sim/simulation_state.hpp), the counters of the run and its
// outputs (named numbers the run layer writes and reads back: stage bookkeeping, trigger
// positions, how many rows and records each output file held), and the averaging's pending
// samples (the snapshots that frames not yet written still need), with the resolved scene the
// run was started with.
//
// Layout: root attributes `format` (1) and `scene` (JSON text); /sim with the state's scalars as
// attributes and its arrays as datasets (particles N x 3, the list's histories E x slots, the
// wall arrays N*walls x slots / x 10, each wall's candidates concatenated with their starts);
// /integers and /numbers, one attribute each; /samples/NNNNNN, snapshot groups as in
// snapshots.h5.
//
// Written atomically: into PATH.writing, flushed to the disk (fsync, and the directory's after
// the rename), then renamed over PATH. A process killed, or a machine losing power, while one is
// written leaves the previous checkpoint whole.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sim/simulation_state.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

struct Checkpoint {
  std::string scene;  // the resolved scene, JSON text
  SimulationState sim;
  std::map<std::string, std::int64_t> integers;
  std::map<std::string, double> numbers;
  std::vector<std::shared_ptr<const Snapshot>> samples;

  // Throws std::runtime_error naming the missing key.
  std::int64_t integer(const std::string& key) const;
  double number(const std::string& key) const;
};

// Throws IoError naming the file; on failure PATH is unchanged.
void write_checkpoint(const std::string& path, const Checkpoint& c);
// Throws IoError naming the file when it is missing, unreadable or not a checkpoint.
Checkpoint read_checkpoint(const std::string& path);

}  // namespace hopper
