#include "run/outputs/averaging_output.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "io/fields_h5.hpp"

namespace hopper {

std::unique_ptr<Averager> make_fields_averager(const std::string& dir,
                                               const AveragingSettings& settings, double density,
                                               AveragerOptions base) {
  const std::string path = (std::filesystem::path(dir) / "fields.h5").string();
  auto writer =
      base.first_frame > 0
          ? std::make_shared<FieldsWriter>(
                FieldsWriter::reopen(path, static_cast<int>(base.first_frame)))
          : std::make_shared<FieldsWriter>(
                path, settings.grid.r(), settings.grid.z(),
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
                                 double status_period, const Checkpoint* from)
    : status_period_(status_period) {
  if (from) base.first_frame = static_cast<std::size_t>(from->integer("averaging.frames"));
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
  if (!from) return;
  samples_.set_position(from->integer("averaging.samples"));
  // The samples of the frames not yet written, in the order they were taken: the averager
  // computes those frames from them and from what comes next, as it would have.
  for (const std::shared_ptr<const Snapshot>& s : from->samples) push(s, {});
}

void AveragingOutput::forget_unneeded() const {
  // Frames written so far, as the averager thread says now. A sample before the first unwritten
  // frame's window (less one interval, for the matching tolerance) is needed by no frame still
  // to write: later windows start later.
  const auto written = static_cast<std::size_t>(averager_->status().frames_written);
  const SamplePlan& plan = averager_->plan();
  if (written >= plan.frames()) {
    pending_.clear();
    return;
  }
  const double keep_from = plan.first_time(written) - plan.interval();
  while (!pending_.empty() && pending_.front()->discharge_time < keep_from) pending_.pop_front();
}

void AveragingOutput::push(std::shared_ptr<const Snapshot> sample,
                           const std::function<void()>& publish) {
  forget_unneeded();
  pending_.push_back(sample);
  const double waited_before = averager_->status().wait_seconds;
  averager_->push(std::move(sample), publish, status_period_);
  if (averager_->status().wait_seconds > waited_before && publish) publish();
}

void AveragingOutput::step(StepContext& ctx) {
  if (!samples_.due(ctx.clock)) return;
  // The step's snapshot (the stored one when it carries what the fields need).
  push(ctx.snapshot(averager_->needs_contacts()), ctx.publish);
}

void AveragingOutput::save(Checkpoint& c) const {
  // Frames written so far, looked at before forgetting: fields.h5 holds at least these (a frame
  // written after this look is cut off on a resume and computed again, the same).
  const auto written = static_cast<std::int64_t>(averager_->status().frames_written);
  forget_unneeded();
  c.integers["averaging.frames"] = written;
  c.integers["averaging.samples"] = samples_.position();
  c.samples.assign(pending_.begin(), pending_.end());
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
