#include "run/outputs/snapshot_output.hpp"

namespace hopper {

SnapshotOutput::SnapshotOutput(SnapshotWriter& store, const OutputDef& output,
                               const Checkpoint* from)
    : store_(store),
      every_(Trigger::every(output.snapshot_interval, Clock::Simulation)),
      contacts_(output.contacts) {
  if (from) every_.set_position(from->integer("snapshots.every"));
}

void SnapshotOutput::save(Checkpoint& c) const {
  c.integers["snapshots.every"] = every_.position();
}

void SnapshotOutput::step(StepContext& ctx) {
  const bool due = every_.due(ctx.clock);
  if (!due && !ctx.last) return;
  ctx.stored = ctx.snapshot(contacts_);
  store_.append(*ctx.stored);
}

}  // namespace hopper
