#include "run/outputs/render_output.hpp"

namespace hopper {

RenderOutput::RenderOutput(SnapshotWriter& store, RenderQueue& queue)
    : store_(store),
      queue_(queue),
      at_(Trigger::at(queue.settings().times, Clock::Discharge, Trigger::Missed::Late)) {}

void RenderOutput::step(StepContext& ctx) {
  if (!at_.due(ctx.clock)) return;
  std::shared_ptr<const Snapshot> s = ctx.snapshot(true);
  if (s != ctx.stored) {
    store_.append(*s);
    ctx.stored = s;
  }
  queue_.push_snapshot(std::move(s));
}

// The images and files still queued are drawn; a failure among them is in status.json
// ("render.errors") and does not fail the run.
void RenderOutput::finish(bool, const std::function<void()>&) { queue_.finish(); }

void RenderOutput::status(RunStatus& st) const { st.extra["render"] = to_json(queue_.status()); }

}  // namespace hopper
