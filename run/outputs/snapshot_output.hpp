// snapshots.h5 (SPEC.md): a snapshot every output.snapshot_interval of simulation time (with
// contacts when output.contacts), at the start and at the last step.
#pragma once

#include "io/snapshot_h5.hpp"
#include "run/outputs/output.hpp"
#include "scene/scene.hpp"

namespace hopper {

class SnapshotOutput : public Output {
 public:
  // `store` is the run's snapshots.h5, shared with the render output.
  // from: a checkpoint to continue from, or nullptr.
  SnapshotOutput(SnapshotWriter& store, const OutputDef& output, const Checkpoint* from);
  void step(StepContext& ctx) override;
  void save(Checkpoint& c) const override;

 private:
  SnapshotWriter& store_;
  Trigger every_;
  bool contacts_;
};

}  // namespace hopper
