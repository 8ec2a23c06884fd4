#include "app/run_job.hpp"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>

#include "analysis/packing.hpp"
#include "io/snapshot_h5.hpp"
#include "sim/simulation.hpp"
#include "sim/stage_runner.hpp"

namespace hopper {

int default_threads() { return std::max(1, omp_get_num_procs()); }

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
  return r;
}

}  // namespace

RunStatus run_scene(const LoadedScene& loaded, const RunOptions& opt) {
  namespace fs = std::filesystem;
  using clock = std::chrono::steady_clock;
  const Scene& scene = loaded.scene;
  fs::create_directories(opt.out_dir);
  write_json_file((fs::path(opt.out_dir) / "scene.json").string(), loaded.resolved);

  RunStatus st;
  st.state = "running";
  auto publish = [&](bool write) {
    if (write) write_status(opt.out_dir, st);
    if (opt.on_status) opt.on_status(st);
  };

  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  Simulation sim(scene, threads);
  StageRunner runner(sim, scene.stages);
  SeriesWriter series((fs::path(opt.out_dir) / "series.csv").string());
  std::optional<SnapshotWriter> snaps;
  if (scene.output.snapshot_interval > 0) {
    snaps.emplace((fs::path(opt.out_dir) / "snapshots.h5").string());
  }
  const double dt = scene.time_step;
  const auto every = [&](double interval) {
    return std::max<std::int64_t>(1, std::llround(interval / dt));
  };
  const std::int64_t series_every = every(scene.output.series_interval);
  const std::int64_t snap_every =
      scene.output.snapshot_interval > 0 ? every(scene.output.snapshot_interval) : 0;

  const auto t0 = clock::now();
  auto last_status = t0;
  std::int64_t steps_at_start = sim.step_count();
  auto fill_status = [&] {
    st.stage = runner.stage_name();
    st.stage_index = static_cast<int>(runner.stage_index());
    st.time = sim.time();
    st.discharge_time = sim.discharge_time();
    st.step = sim.step_count();
    st.progress = runner.progress();
    st.particles = static_cast<std::int64_t>(sim.particles().size());
    st.discharged = sim.discharged();
    st.wall_seconds = std::chrono::duration<double>(clock::now() - t0).count();
    if (st.wall_seconds > 0) {
      st.particle_steps_per_s = static_cast<double>(sim.step_count() - steps_at_start) *
                                static_cast<double>(sim.particles().size()) / st.wall_seconds;
    }
  };
  auto write_snapshot = [&] {
    if (snaps) snaps->append(sim.snapshot(scene.output.contacts));
  };

  // The settled bed, measured when the orifice opens (or at the end of a run that never opens
  // it): height and packing fraction, in status.json as "packing".
  bool packing_done = false;
  auto report_packing = [&] {
    if (packing_done || !scene.hopper) return;
    packing_done = true;
    const PackingReport pr = measure_packing(sim.snapshot(false), scene.hopper->diameter / 2.0,
                                             0.0, scene.material.density);
    st.extra["packing"] = {{"time", sim.time()},
                           {"particles", pr.particles},
                           {"top", pr.top},
                           {"bed_height", pr.bed_height},
                           {"packing_fraction", pr.packing_fraction},
                           {"bulk_density", pr.bulk_density}};
  };

  series.append(series_row(sim, runner));
  write_snapshot();
  fill_status();
  publish(true);
  std::size_t last_stage = runner.stage_index();
  try {
    while (!runner.done()) {
      if (opt.stop && opt.stop->load(std::memory_order_relaxed)) {
        st.state = "stopped";
        break;
      }
      runner.step();
      const std::int64_t s = sim.step_count();
      const bool stage_changed = runner.stage_index() != last_stage;
      last_stage = runner.stage_index();
      if (stage_changed && sim.orifice_open()) report_packing();
      // A snapshot step always has its series row too (SPEC.md: a row at least every
      // snapshot interval); the last step has both.
      const bool snap_due = snap_every > 0 && (s % snap_every == 0 || runner.done());
      if (s % series_every == 0 || snap_due || stage_changed || runner.done()) {
        series.append(series_row(sim, runner));
      }
      if (snap_due) write_snapshot();
      const auto now = clock::now();
      if (std::chrono::duration<double>(now - last_status).count() >= opt.status_period) {
        last_status = now;
        fill_status();
        publish(true);
      }
    }
    if (st.state == "running") st.state = "finished";
  } catch (const NumericalFailure& e) {
    st.state = "failed";
    st.error = e.what();
  }
  report_packing();
  fill_status();
  if (st.state == "finished") st.progress = 1.0;
  publish(true);
  return st;
}

}  // namespace hopper
