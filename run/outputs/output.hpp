// A run's output: a writer that looks at every step and writes what its trigger
// (run/schedule.hpp) says is due. Adding an output is one new file here and one line in
// run/run.cpp's list (STYLE.md 13); the run loop knows nothing of what each writes.
//
// Outputs run in the order of that list, so that within a step the series row comes before the
// snapshot, the snapshot before the image drawn from it, and the averaging sample last (it
// reuses the stored snapshot when that carries what it needs).
#pragma once

#include <functional>
#include <memory>

#include "io/checkpoint_h5.hpp"
#include "io/run_files.hpp"
#include "run/schedule.hpp"
#include "run/stage_runner.hpp"
#include "sim/simulation.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// What an output sees of one step (the start of the run counts as a step).
class StepContext {
 public:
  StepContext(const Simulation& s, const StageRunner& r, StepClock c)
      : sim(s), runner(r), clock(c) {}

  const Simulation& sim;
  const StageRunner& runner;
  const StepClock clock;
  bool start = false;          // the state before the first step
  bool stage_changed = false;  // this step ended a stage (and began the next, if any)
  bool last = false;           // the run's last step

  // The step's snapshot, shared by every output that wants one: taken at the first request,
  // and taken again with contacts when a later request needs them. Only reads the simulation.
  std::shared_ptr<const Snapshot> snapshot(bool contacts) {
    if (!snap_ || (contacts && !snap_->has_contacts)) {
      snap_ = std::make_shared<const Snapshot>(sim.snapshot(contacts));
    }
    return snap_;
  }
  // The snapshot stored in snapshots.h5 at this step, so that no output stores it twice.
  std::shared_ptr<const Snapshot> stored;
  // Writes the status now (an output that waits, e.g. for the averaging thread, keeps
  // status.json current through it).
  std::function<void()> publish;

 private:
  std::shared_ptr<const Snapshot> snap_;
};

class Output {
 public:
  virtual ~Output() = default;
  // After every step, and once before the first.
  virtual void step(StepContext& ctx) = 0;
  // After the last step, in the reverse order of the list (so that the averaging hands its last
  // frames to the render thread before that ends); stopped: the run was stopped (work still
  // queued may be dropped). `publish` writes the status now, for an output that waits. May
  // throw a Failure.
  virtual void finish(bool /*stopped*/, const std::function<void()>& /*publish*/) {}
  // Its part of the status (status.json), when the run's status is refreshed.
  virtual void status(RunStatus& /*st*/) const {}
  // Its part of a checkpoint (io/checkpoint_h5.hpp), under keys of its own ("series.rows"): what
  // it needs to continue where it is. A resumed run's outputs are made from the checkpoint
  // (each constructor takes it) and continue from there.
  virtual void save(Checkpoint& /*c*/) const {}
};

}  // namespace hopper
