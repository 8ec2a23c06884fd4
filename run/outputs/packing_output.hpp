// The settled bed (status.json "packing"): height and packing fraction of the hopper's packing
// (analysis/packing.hpp), measured once, when a stage opens the orifice or, for a run that never
// opens it, at the end.
#pragma once

#include <optional>

#include "analysis/packing.hpp"
#include "run/outputs/output.hpp"
#include "scene/scene.hpp"

namespace hopper {

class PackingOutput : public Output {
 public:
  // from: a checkpoint to continue from (with the report if it was made), or nullptr.
  PackingOutput(const HopperDef& hopper, double density, const Checkpoint* from);
  void step(StepContext& ctx) override;
  void finish(bool stopped, const std::function<void()>& publish) override;
  void status(RunStatus& st) const override;
  void save(Checkpoint& c) const override;

 private:
  void measure(const Simulation& sim);  // once

  double radius_, density_;
  const Simulation* sim_ = nullptr;  // for the measurement at the end
  std::optional<PackingReport> report_;
  double time_ = 0;  // of the measurement [sqrt(d/g)]
};

}  // namespace hopper
