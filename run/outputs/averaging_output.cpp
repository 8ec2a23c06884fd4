#include "run/outputs/averaging_output.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "io/fields_h5.hpp"
#include "run/stage_runner.hpp"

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
  base.every = settings.every;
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
  // The frames of `every` up to the longest the discharge may last (its end is known at the end).
  const double until = planned_discharge_duration(scene.stages);
  base.until = until;
  averager_ = make_fields_averager(dir, scene.averaging, scene.material.density, std::move(base));
  // The trigger's own plan (a plan is read by one thread; the averager's is its thread's), and
  // this thread's for what a checkpoint keeps.
  auto plan = std::make_shared<SamplePlan>(scene.averaging, until);
  samples_ = Trigger::generated([plan](double after) { return plan->next_target(after); },
                                Clock::Discharge, Trigger::Missed::Drop);
  plan_ = std::make_unique<SamplePlan>(scene.averaging, until);
  if (!from) return;
  samples_.set_position(from->integer("averaging.samples"));
  if (from->integer("averaging.discharged") != 0) {
    last_discharge_time_ = from->number("averaging.last_discharge_time");
  }
  // The samples of the frames not yet written, in the order they were taken: the averager
  // computes those frames from them and from what comes next, as it would have.
  for (const std::shared_ptr<const Snapshot>& s : from->samples) push(s, {});
}

void AveragingOutput::forget_unneeded(std::size_t written) const {
  // `written`: frames written so far, as the averager thread said. A sample before the first
  // unwritten frame's window (less one interval, for the matching tolerance) is needed by no
  // frame still to write: later windows start later.
  if (written < released_) return;  // frames are written in order: nothing new
  plan_->release_before(written);
  released_ = written;
  if (plan_->frame(written) == nullptr) {
    pending_.clear();
    return;
  }
  const double keep_from = plan_->first_time(written) - plan_->interval();
  while (!pending_.empty() && pending_.front()->discharge_time < keep_from) pending_.pop_front();
}

void AveragingOutput::push(std::shared_ptr<const Snapshot> sample,
                           const std::function<void()>& publish) {
  forget_unneeded(static_cast<std::size_t>(averager_->status().frames_written));
  pending_.push_back(sample);
  const double waited_before = averager_->status().wait_seconds;
  averager_->push(std::move(sample), publish, status_period_);
  if (averager_->status().wait_seconds > waited_before && publish) publish();
}

void AveragingOutput::step(StepContext& ctx) {
  if (ctx.clock.discharge_time) last_discharge_time_ = ctx.clock.discharge_time;
  if (!samples_.due(ctx.clock)) return;
  // The step's snapshot (the stored one when it carries what the fields need).
  push(ctx.snapshot(averager_->needs_contacts()), ctx.publish);
}

// The windows still open (cut by the end of the run) are computed unless the run was stopped;
// status.json goes on saying how far it is.
void AveragingOutput::finish(bool stopped, const std::function<void()>& publish) {
  if (stopped) {
    averager_->stop();
  } else {
    // No discharge at all: no frame of `every`.
    averager_->finish(publish, status_period_, last_discharge_time_.value_or(-INFINITY));
  }
}

void AveragingOutput::status(RunStatus& st) const {
  st.extra["averaging"] = to_json(averager_->status(), st.wall_seconds);
}

void AveragingOutput::save(Checkpoint& c) const {
  // Frames written so far, looked at before forgetting: fields.h5 holds at least these (a frame
  // written after this look is cut off on a resume and computed again, the same).
  // Only the samples no frame after those needs are forgotten: the averager may write more
  // frames meanwhile, but a resume computes them again from the samples kept here.
  const auto written = static_cast<std::int64_t>(averager_->status().frames_written);
  forget_unneeded(static_cast<std::size_t>(written));
  c.integers["averaging.frames"] = written;
  c.integers["averaging.samples"] = samples_.position();
  c.integers["averaging.discharged"] = last_discharge_time_ ? 1 : 0;
  if (last_discharge_time_) c.numbers["averaging.last_discharge_time"] = *last_discharge_time_;
  c.samples.assign(pending_.begin(), pending_.end());
}

}  // namespace hopper
