// Runs a scene's stages in order (SPEC.md `stages`): each lasts its `duration`, or until the
// kinetic energy per particle falls below `until.kinetic_energy_below` (checked every
// `check_interval`), at most `max_duration`. A stage with open_orifice opens the orifice when it
// begins; once open it stays open.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace hopper {

// Where a StageRunner is (for checkpoints): the stage, and when it and its checks began.
struct StageRunnerState {
  std::int64_t index = 0;
  double stage_start = 0;  // [sqrt(d/g)]
  std::int64_t stage_start_step = 0;
  std::int64_t next_check_step = 0;
};

// A stage's planned length: its duration, or for an `until` stage its max_duration.
double planned_length(const StageDef& stage);
// The longest the discharge clock can run: the planned lengths of the stages from the first
// that opens the orifice on (all of them when none does: the discharge clock is then the time
// since the start).
double planned_discharge_duration(const std::vector<StageDef>& stages);

class StageRunner {
 public:
  StageRunner(Simulation& sim, std::vector<StageDef> stages);
  // Continues from `state` (a checkpoint of a runner of the same stages): nothing is begun
  // again, so an orifice is not opened twice.
  StageRunner(Simulation& sim, std::vector<StageDef> stages, const StageRunnerState& state);
  StageRunnerState state() const;

  bool done() const { return index_ >= stages_.size(); }
  // Advances one time step (and the stage bookkeeping). Does nothing when done.
  void step();
  std::size_t stage_index() const { return index_; }
  const std::string& stage_name() const;
  double stage_elapsed() const;
  // 0..1: completed stage time over the planned total (an `until` stage counts its
  // max_duration until it ends).
  double progress() const;
  // The planned end time of the whole run if every `until` stage ran to its max_duration.
  double planned_duration() const;

  // Kinetic energy checks happen this often [sqrt(d/g)].
  double check_interval = 0.05;

 private:
  void begin_stage();
  double stage_length(std::size_t k) const;  // planned length

  Simulation& sim_;
  std::vector<StageDef> stages_;
  std::size_t index_ = 0;
  double stage_start_ = 0;
  std::int64_t stage_start_step_ = 0;
  std::int64_t next_check_step_ = 0;
};

}  // namespace hopper
