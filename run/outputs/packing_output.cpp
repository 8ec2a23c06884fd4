#include "run/outputs/packing_output.hpp"

namespace hopper {

PackingOutput::PackingOutput(const HopperDef& hopper, double density)
    : radius_(hopper.diameter / 2.0), density_(density) {}

void PackingOutput::measure(const Simulation& sim) {
  if (report_) return;
  report_ = measure_packing(sim.snapshot(false), radius_, 0.0, density_);
  time_ = sim.time();
}

void PackingOutput::step(StepContext& ctx) {
  sim_ = &ctx.sim;
  if (ctx.stage_changed && ctx.sim.orifice_open()) measure(ctx.sim);
}

void PackingOutput::finish(bool, const std::function<void()>&) {
  if (sim_) measure(*sim_);
}

void PackingOutput::status(RunStatus& st) const {
  if (!report_) return;
  st.extra["packing"] = {{"time", time_},
                         {"particles", report_->particles},
                         {"top", report_->top},
                         {"bed_height", report_->bed_height},
                         {"packing_fraction", report_->packing_fraction},
                         {"bulk_density", report_->bulk_density}};
}

}  // namespace hopper
