#include "run/outputs/packing_output.hpp"

namespace hopper {

PackingOutput::PackingOutput(const HopperDef& hopper, double density, const Checkpoint* from)
    : radius_(hopper.diameter / 2.0), density_(density) {
  if (from && from->integer("packing.measured") != 0) {
    PackingReport r;
    r.particles = from->integer("packing.particles");
    r.top = from->number("packing.top");
    r.packing_fraction = from->number("packing.packing_fraction");
    r.bulk_density = from->number("packing.bulk_density");
    r.bed_height = from->number("packing.bed_height");
    r.particle_volume = from->number("packing.particle_volume");
    report_ = r;
    time_ = from->number("packing.time");
  }
}

void PackingOutput::save(Checkpoint& c) const {
  c.integers["packing.measured"] = report_ ? 1 : 0;
  if (!report_) return;
  c.integers["packing.particles"] = report_->particles;
  c.numbers["packing.top"] = report_->top;
  c.numbers["packing.packing_fraction"] = report_->packing_fraction;
  c.numbers["packing.bulk_density"] = report_->bulk_density;
  c.numbers["packing.bed_height"] = report_->bed_height;
  c.numbers["packing.particle_volume"] = report_->particle_volume;
  c.numbers["packing.time"] = time_;
}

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
