// The images and VTK files at render.times (SPEC.md): at the step nearest each discharge time
// (a time before the discharge's first step is drawn at it), a snapshot with contacts (for
// force_network and contacts_T.vtu) stored in snapshots.h5 after any regular one of the same
// step, handed to the render thread. The fields kinds are drawn from the averager's frames
// (run/outputs/averaging_output.hpp).
#pragma once

#include <string>

#include "io/snapshot_h5.hpp"
#include "run/outputs/output.hpp"
#include "run/render_queue.hpp"

namespace hopper {

class RenderOutput : public Output {
 public:
  // from: a checkpoint to continue from, or nullptr. A resumed run first draws what the render
  // thread had not drawn when the checkpoint was taken (from the stored snapshot and frame of
  // each time passed: the same input, the same pixels).
  RenderOutput(const std::string& run_dir, SnapshotWriter& store, RenderQueue& queue,
               double time_step, const Checkpoint* from);
  void step(StepContext& ctx) override;
  void finish(bool stopped, const std::function<void()>& publish) override;
  void status(RunStatus& st) const override;
  void save(Checkpoint& c) const override;

 private:
  SnapshotWriter& store_;
  RenderQueue& queue_;
  Trigger at_;
};

}  // namespace hopper
