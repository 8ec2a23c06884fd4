#include "run/outputs/series_output.hpp"

namespace hopper {
namespace {

SeriesRow series_row(const Simulation& sim, const StageRunner& runner) {
  const Energies e = sim.energies();
  SeriesRow r{};
  r.time = sim.time();
  r.stage = static_cast<int>(runner.stage_index());
  r.particles = static_cast<std::int64_t>(sim.particles().size());
  r.discharged = sim.discharged();
  r.kinetic_energy = e.kinetic();
  r.wall_force = sim.wall_force();
  r.discharge_time = sim.discharge_time();
  r.rotational_energy = e.rotational;
  r.potential_energy = e.potential;
  r.elastic_energy = e.elastic;
  r.contacts = sim.contact_count();
  for (double m : sim.particles().mass) r.mass += m;
  return r;
}

}  // namespace

SeriesOutput::SeriesOutput(const std::string& path, const OutputDef& output,
                           const Checkpoint* from)
    : writer_(from ? SeriesWriter::reopen(path, from->integer("series.bytes"),
                                          from->integer("series.rows"))
                   : SeriesWriter(path)),
      every_(Trigger::every(output.series_interval, Clock::Simulation)) {
  if (output.snapshot_interval > 0) {
    at_snapshots_ = Trigger::every(output.snapshot_interval, Clock::Simulation);
  }
  if (from) {
    every_.set_position(from->integer("series.every"));
    at_snapshots_.set_position(from->integer("series.at_snapshots"));
  }
}

void SeriesOutput::save(Checkpoint& c) const {
  c.integers["series.bytes"] = writer_.bytes();
  c.integers["series.rows"] = writer_.rows();
  c.integers["series.every"] = every_.position();
  c.integers["series.at_snapshots"] = at_snapshots_.position();
}

void SeriesOutput::step(StepContext& ctx) {
  // Both triggers advance at every step.
  const bool periodic = every_.due(ctx.clock);
  const bool snapshot = at_snapshots_.due(ctx.clock);
  if (periodic || snapshot || ctx.start || ctx.stage_changed || ctx.last) {
    writer_.append(series_row(ctx.sim, ctx.runner));
  }
}

}  // namespace hopper
