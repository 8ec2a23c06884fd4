// The averaging (SPEC.md averaging, fields.h5): at the step nearest each time of the sample
// plan (analysis/averager.hpp: the grid of every frame's window on the discharge clock, the
// frames at averaging.times and every averaging.every up to the end of the discharge, made
// one at a time; a time the discharge had passed is dropped, not taken late), a snapshot (with contacts when the
// fields need them) handed to the averaging thread, which writes each frame to fields.h5 as
// its window completes. When the queue is full the simulation waits, keeping status.json
// current ("averaging.waiting"); a sample is never dropped.
#pragma once

#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "analysis/averager.hpp"
#include "run/outputs/output.hpp"
#include "run/render_queue.hpp"

namespace hopper {

// An Averager writing DIR/fields.h5 (created here, before the first sample; or, with
// base.first_frame > 0, continued after its first frames, the rest removed) with `settings`
// (their times and every are the frames'; base.until bounds every); base.on_frame, if set, is
// called after each frame is written. Shared by runs and replays (run/replay.hpp).
std::unique_ptr<Averager> make_fields_averager(const std::string& dir,
                                               const AveragingSettings& settings, double density,
                                               AveragerOptions base);

class AveragingOutput : public Output {
 public:
  // renders: the run's render thread, which draws the field kinds of the frames at its times
  // (nullptr: none). status_period: how often status.json is refreshed while waiting.
  // from: a checkpoint to continue from (fields.h5 cut back to its frames, its samples handed to
  // the averager again), or nullptr.
  AveragingOutput(const std::string& dir, const Scene& scene, AveragerOptions base,
                  RenderQueue* renders, double status_period, const Checkpoint* from);
  void step(StepContext& ctx) override;
  void finish(bool stopped, const std::function<void()>& publish) override;
  void status(RunStatus& st) const override;
  // The frames written, and the samples handed over that a frame not yet written still needs
  // (held here as long as that is so: the averager's own copies are the same objects).
  void save(Checkpoint& c) const override;

 private:
  void push(std::shared_ptr<const Snapshot> sample, const std::function<void()>& publish);
  void forget_unneeded(std::size_t written) const;

  std::unique_ptr<Averager> averager_;
  Trigger samples_;
  double status_period_;
  mutable std::deque<std::shared_ptr<const Snapshot>> pending_;  // ascending discharge time
  // This thread's copy of the frame plan, for which samples pending_ still needs.
  std::unique_ptr<SamplePlan> plan_;
  mutable std::size_t released_ = 0;  // frames before this one written, released from plan_
  std::optional<double> last_discharge_time_;  // the discharge clock's last reading
};

}  // namespace hopper
