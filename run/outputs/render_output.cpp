#include "run/outputs/render_output.hpp"

#include <algorithm>
#include <cmath>

namespace hopper {

namespace {

// At a resumed run's start: every image and VTK file of a render time already passed that is not
// there (the files are written under another name and renamed, so one there is whole).
void redraw_missing(const std::string& run_dir, const RenderSettings& settings,
                    const std::vector<double>& passed) {
  const RunFrames frames = list_run_frames(run_dir);
  const auto stored = [](const std::vector<double>& times, double t) {
    return std::any_of(times.begin(), times.end(), [t](double s) { return std::abs(s - t) < 1e-9; });
  };
  for (const double t : passed) {
    const bool snapshot = stored(frames.snapshots, t), frame = stored(frames.fields, t);
    for (const std::string& kind : settings.images) {
      if (is_field_kind(kind) ? frame : snapshot) ensure_run_image(run_dir, kind, t);
    }
    if (snapshot) {
      ensure_run_vtu(run_dir, "particles", t);
      ensure_run_vtu(run_dir, "contacts", t);
    }
    if (frame) ensure_run_vtu(run_dir, "fields", t);
  }
}

}  // namespace

RenderOutput::RenderOutput(const std::string& run_dir, SnapshotWriter& store, RenderQueue& queue,
                           const Checkpoint* from)
    : store_(store),
      queue_(queue),
      at_(Trigger::at(queue.settings().times, Clock::Discharge, Trigger::Missed::Late)) {
  if (!from) return;
  const std::int64_t next = from->integer("render.next");
  at_.set_position(next);
  const std::vector<double>& times = queue.settings().times;
  redraw_missing(run_dir, queue.settings(),
                 std::vector<double>(times.begin(), times.begin() + next));
}

void RenderOutput::save(Checkpoint& c) const { c.integers["render.next"] = at_.position(); }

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
