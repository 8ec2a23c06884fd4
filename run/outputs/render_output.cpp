#include "run/outputs/render_output.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>

namespace hopper {

namespace {

// At a resumed run's start: every image and VTK file of a render time already passed that is not
// there (the files are written under another name and renamed, so one there is whole), drawn as
// the render thread draws them: from the snapshot taken at the step nearest the time (labelled
// with its discharge time) and from the frame of that time.
void redraw_missing(const std::string& run_dir, const RenderSettings& settings,
                    const std::vector<double>& passed, double half_step) {
  const RunFrames frames = list_run_frames(run_dir);
  const auto stored = [](const std::vector<double>& times, double t, double tolerance) {
    const auto it = std::find_if(times.begin(), times.end(),
                                 [&](double s) { return std::abs(s - t) <= tolerance; });
    return it == times.end() ? std::optional<double>() : std::optional<double>(*it);
  };
  namespace fs = std::filesystem;
  for (const double t : passed) {
    const std::optional<double> snapshot = stored(frames.snapshots, t, half_step);
    const std::optional<double> frame = stored(frames.fields, t, 1e-9);
    for (const std::string& kind : settings.images) {
      if (is_field_kind(kind)) {
        if (frame) ensure_run_image(run_dir, kind, *frame);
      } else if (!snapshot) {
        continue;
      } else if (kind == "weighting_function") {
        // Labelled by the snapshot's time, as the render thread labels it (ensure_run_image
        // would take the nearest fields frame's).
        const fs::path png =
            fs::path(run_dir) / "images" / (kind + "_" + time_label(*snapshot) + ".png");
        if (!fs::exists(png)) render_weighting_kind(run_dir, *snapshot, settings);
      } else {
        ensure_run_image(run_dir, kind, *snapshot);
      }
    }
    if (snapshot) {
      ensure_run_vtu(run_dir, "particles", *snapshot);
      ensure_run_vtu(run_dir, "contacts", *snapshot);
    }
    if (frame) ensure_run_vtu(run_dir, "fields", *frame);
  }
}

}  // namespace

RenderOutput::RenderOutput(const std::string& run_dir, SnapshotWriter& store, RenderQueue& queue,
                           double time_step, const Checkpoint* from)
    : store_(store),
      queue_(queue),
      at_(Trigger::at(queue.settings().times, Clock::Discharge, Trigger::Missed::Late)) {
  if (!from) return;
  const std::int64_t next = from->integer("render.next");
  at_.set_position(next);
  const std::vector<double>& times = queue.settings().times;
  const double half_step = 0.5 * time_step * (1 + 1e-6);
  redraw_missing(run_dir, queue.settings(),
                 std::vector<double>(times.begin(), times.begin() + next), half_step);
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

// The images and files still queued are drawn (dropped when the run was stopped: hopper resume
// draws them); a failure among them is in status.json ("render.errors") and does not fail the
// run.
void RenderOutput::finish(bool stopped, const std::function<void()>&) {
  if (stopped) queue_.cancel();
  queue_.finish();
}

void RenderOutput::status(RunStatus& st) const { st.extra["render"] = to_json(queue_.status()); }

}  // namespace hopper
