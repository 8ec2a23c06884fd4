// The images and VTK files at render.times (SPEC.md): at the step nearest each discharge time
// (a time before the discharge's first step is drawn at it), a snapshot with contacts (for
// force_network and contacts_T.vtu) stored in snapshots.h5 after any regular one of the same
// step, handed to the render thread. The fields kinds are drawn from the averager's frames
// (run/outputs/averaging_output.hpp).
#pragma once

#include "io/snapshot_h5.hpp"
#include "run/outputs/output.hpp"
#include "run/render_queue.hpp"

namespace hopper {

class RenderOutput : public Output {
 public:
  RenderOutput(SnapshotWriter& store, RenderQueue& queue);
  void step(StepContext& ctx) override;
  void finish(bool stopped, const std::function<void()>& publish) override;
  void status(RunStatus& st) const override;

 private:
  SnapshotWriter& store_;
  RenderQueue& queue_;
  Trigger at_;
};

}  // namespace hopper
