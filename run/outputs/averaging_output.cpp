#include "run/outputs/averaging_output.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "io/fields_h5.hpp"

namespace hopper {

std::unique_ptr<Averager> make_fields_averager(const std::string& dir,
                                               const AveragingSettings& settings, double density,
                                               AveragerOptions base) {
  auto writer = std::make_shared<FieldsWriter>(
      (std::filesystem::path(dir) / "fields.h5").string(), settings.grid.r(), settings.grid.z(),
      FieldsFileAttributes{kernel_name(settings.kernel), settings.spatial_width,
                           settings.temporal_width, settings.sample_interval,
                           settings.azimuthal_samples, settings.symmetric_two_point,
                           settings.grid.spacing});
  FrameAttributes attributes;
  attributes.kernel = kernel_name(settings.kernel);
  attributes.spatial_width = settings.spatial_width;
  attributes.temporal_width = settings.temporal_width;
  attributes.sample_interval = settings.sample_interval;
  base.settings = settings;
  base.times = settings.times;
  base.density = density;
  auto forward = std::move(base.on_frame);
  // Runs in the averager thread, which alone uses the writer.
  base.on_frame = [writer, attributes, forward](const AveragedFrame& f) mutable {
    attributes.requested_time = f.requested_time;
    attributes.samples = f.samples;
    attributes.complete = f.complete;
    writer->append(f.fields, attributes);
    if (forward) forward(f);
  };
  return std::make_unique<Averager>(std::move(base));
}

AveragingOutput::AveragingOutput(const std::string& dir, const Scene& scene,
                                 AveragerOptions base, RenderQueue* renders,
                                 double status_period)
    : status_period_(status_period) {
  // A sample stands for its grid time within half a step (the step nearest it).
  base.match_tolerance = 0.5 * scene.time_step * (1 + 1e-6);
  if (renders) {
    // In the averager thread: a frame at a render.times entry goes to the render thread.
    base.on_frame = [renders](const AveragedFrame& f) {
      const std::vector<double>& rt = renders->settings().times;
      if (std::any_of(rt.begin(), rt.end(),
                      [&](double t) { return std::abs(t - f.requested_time) < 1e-9; })) {
        renders->push_fields(std::make_shared<const FieldFrame>(f.fields));
      }
    };
  }
  averager_ = make_fields_averager(dir, scene.averaging, scene.material.density, std::move(base));
  samples_ = Trigger::at(averager_->plan().targets(), Clock::Discharge, Trigger::Missed::Drop);
}

void AveragingOutput::step(StepContext& ctx) {
  if (!samples_.due(ctx.clock)) return;
  // The step's snapshot (the stored one when it carries what the fields need).
  std::shared_ptr<const Snapshot> sample = ctx.snapshot(averager_->needs_contacts());
  const double waited_before = averager_->status().wait_seconds;
  averager_->push(std::move(sample), ctx.publish, status_period_);
  if (averager_->status().wait_seconds > waited_before && ctx.publish) ctx.publish();
}

// The windows still open (cut by the end of the run) are computed unless the run was stopped;
// status.json goes on saying how far it is.
void AveragingOutput::finish(bool stopped, const std::function<void()>& publish) {
  if (stopped) {
    averager_->stop();
  } else {
    averager_->finish(publish, status_period_);
  }
}

void AveragingOutput::status(RunStatus& st) const {
  st.extra["averaging"] = to_json(averager_->status(), st.wall_seconds);
}

}  // namespace hopper
