#include "app/bench.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>

#include "analysis/averager.hpp"
#include "analysis/fields.hpp"
#include "io/snapshot_h5.hpp"
#include "run/replay.hpp"
#include "run/run.hpp"
#include "run/stage_runner.hpp"
#include "sim/contact/hooke_normal.hpp"
#include "sim/simulation.hpp"

namespace hopper {

namespace {

// A scene that starts from `state` exactly (velocities, spins and overlaps kept).
Scene scene_from_state(const Scene& base, const std::vector<ParticleInit>& state) {
  Scene s = base;
  s.particles.kind = SourceKind::List;
  s.particles.list = state;
  s.particles.physical_state = true;
  return s;
}

std::vector<ParticleInit> state_of(const Simulation& sim) {
  const Particles& p = sim.particles();
  std::vector<ParticleInit> out(p.size());
  for (std::size_t k = 0; k < p.size(); ++k) {
    out[k].position = {p.x[k].x(), p.x[k].y(), p.x[k].z()};
    out[k].velocity = {p.v[k].x(), p.v[k].y(), p.v[k].z()};
    out[k].angular_velocity = {p.w[k].x(), p.w[k].y(), p.w[k].z()};
    out[k].diameter = 2.0 * p.radius[k];
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Force evaluations per second on the frozen settled state: the cost of the contact loops alone,
// free of what an effect does to the dynamics (a packing without damping rattles, and rattling
// rebuilds the list more often).
double force_evaluations_per_s(const Scene& scene, int threads, int evaluations, int repeat) {
  std::vector<double> runs;
  for (int r = 0; r < repeat; ++r) {
    Simulation sim(scene, threads);
    sim.open_orifice();
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < evaluations; ++k) sim.evaluate_forces();
    runs.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return evaluations / median(runs);
}

std::string hex_hash(std::uint64_t h) {
  char buf[19];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

struct Timing {
  double median_s = 0;
  std::vector<double> runs;
  std::size_t particles = 0;
  double rebuilds_per_step = 0;
  double contacts_per_particle = 0;
  std::uint64_t state_hash = 0;  // Simulation::state_hash after the steps (the same every run)
};

Timing time_variant(const Scene& scene, int threads, long long steps, int repeat) {
  Timing t;
  for (int r = 0; r < repeat; ++r) {
    Simulation sim(scene, threads);
    sim.open_orifice();
    sim.run_steps(50);  // warm the caches and the list
    const auto builds0 = sim.neighbor_list().builds;
    const auto t0 = std::chrono::steady_clock::now();
    sim.run_steps(steps);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t.runs.push_back(s);
    t.particles = sim.particles().size();
    t.rebuilds_per_step =
        static_cast<double>(sim.neighbor_list().builds - builds0) / static_cast<double>(steps);
    t.contacts_per_particle = static_cast<double>(sim.contact_count()) /
                              static_cast<double>(std::max<std::size_t>(1, t.particles));
    t.state_hash = sim.state_hash();
  }
  t.median_s = median(t.runs);
  return t;
}

// One frame's averaging cost on the packing after 200 steps of discharge (its contacts
// included), at the scene's averaging settings: the frame holds 2 L_t / sample_interval + 1
// samples, timed here as that many copies of the one snapshot (the cost is per sample and per
// probe; the values do not matter). Also an estimate of the keep-up ratio: the averaging time
// of the scene's frames over the simulation time of its discharge at the measured throughput
// (the real ratio of a run is status.json's averaging.busy_per_wall).
nlohmann::json time_averaging(const LoadedScene& loaded, const Scene& base, int threads,
                              double particle_steps_per_s, double step_s, bool quiet) {
  AveragingSettings settings = loaded.scene.averaging;
  // The scene's frames: its times, and with averaging.every those over the longest discharge
  // its stages allow.
  const std::vector<double> times =
      SamplePlan(settings, planned_discharge_duration(loaded.scene.stages)).frame_times();
  Simulation sim(base, threads);
  sim.open_orifice();
  sim.run_steps(200);
  const auto snap = std::make_shared<const Snapshot>(sim.snapshot(true));
  const SamplePlan plan(times.empty() ? std::vector<double>{100.0} : times, settings);
  const int per_frame = settings.temporal_width > 0 ? 2 * plan.half_count() + 1 : 1;
  const std::vector<WeightedSample> samples(static_cast<std::size_t>(per_frame),
                                            WeightedSample{snap, 1.0 / per_frame});
  const int before = omp_get_max_threads();
  omp_set_num_threads(threads);
  auto time_frame = [&](const FieldSelection& f, const char* what) {
    AveragingSettings s = settings;
    s.fields = f;
    const auto t0 = std::chrono::steady_clock::now();
    compute_frame(samples, s, base.material.density, 0, 0);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!quiet) std::fprintf(stderr, "averaging, %s: %.2f s per frame\n", what, sec);
    return sec;
  };
  FieldSelection density_only{true, false, false, false, false, false};
  const double density_s = time_frame(density_only, "density only");
  const double scene_s = time_frame(settings.fields, "the scene's fields");
  const double all_s = time_frame(FieldSelection{}, "all fields");
  // Each field alone (the density comes with every one; stress and couple stress with their
  // parts).
  nlohmann::json by_field = nlohmann::json::object();
  for (const char* name :
       {"velocity", "angular_velocity", "stress", "couple_stress", "spin_supply"}) {
    FieldSelection one = density_only;
    const std::string n = name;
    one.velocity = n == "velocity";
    one.angular_velocity = n == "angular_velocity";
    one.stress = n == "stress";
    one.couple_stress = n == "couple_stress";
    one.spin_supply = n == "spin_supply";
    by_field[n] = time_frame(one, name);
  }
  by_field["density"] = density_s;
  omp_set_num_threads(before);
  // Simulation wall time of the discharge up to the last frame's window end, at this rate.
  const double last = times.empty() ? 0.0 : times.back() + plan.half_count() * plan.interval();
  const double sim_s =
      last / base.time_step * static_cast<double>(sim.particles().size()) / particle_steps_per_s;
  return {{"kernel", kernel_name(settings.kernel)},
          {"spatial_width", settings.spatial_width},
          {"temporal_width", settings.temporal_width},
          {"sample_interval", settings.sample_interval},
          {"grid_points", settings.grid.r().size() * settings.grid.z().size()},
          {"azimuthal_samples", settings.azimuthal_samples},
          {"samples_per_frame", per_frame},
          {"particles", sim.particles().size()},
          {"contacts", snap->contacts.size()},
          {"threads", threads},
          {"frame_s_density_only", density_s},
          {"frame_s_scene_fields", scene_s},
          {"frame_s_all_fields", all_s},
          {"frame_s_by_field", by_field},
          // An all-fields frame in simulation steps of the same packing on the same threads
          // (the step timed above, in this run).
          {"seconds_per_step", step_s},
          {"frame_steps_all_fields", step_s > 0 ? all_s / step_s : 0.0},
          {"density_over_all", density_s / all_s},
          {"frames", times.size()},
          {"simulation_s_to_last_frame", sim_s},
          {"keep_up_ratio_estimate",
           sim_s > 0 ? scene_s * static_cast<double>(times.size()) / sim_s : 0.0}};
}

}  // namespace

nlohmann::json run_bench(const LoadedScene& loaded, const BenchOptions& opt) {
  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  std::vector<ParticleInit> state;
  double settle_s = 0;
  double settled_time = 0;
  if (!opt.settled.empty()) {
    state = read_particles_from_snapshot(opt.settled, "last");
  } else {
    Simulation sim(loaded.scene, threads);
    std::vector<StageDef> before;
    for (const StageDef& s : loaded.scene.stages) {
      if (s.open_orifice) break;
      before.push_back(s);
    }
    StageRunner runner(sim, before);
    const auto t0 = std::chrono::steady_clock::now();
    int last = -1;
    while (!runner.done()) {
      runner.step();
      const int pct = static_cast<int>(runner.progress() * 100);
      if (!opt.quiet && pct / 10 != last / 10) {
        std::fprintf(stderr, "settling %d%% (t=%.2f, KE/particle %.3g)\n", pct, sim.time(),
                     sim.kinetic_energy_per_particle());
        last = pct;
      }
    }
    settle_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    settled_time = sim.time();
    state = state_of(sim);
    if (!opt.save_settled.empty()) {
      SnapshotWriter w(opt.save_settled);
      w.append(sim.snapshot(false));
    }
  }
  const Scene base = scene_from_state(loaded.scene, state);
  const Timing full = time_variant(base, threads, opt.steps, opt.repeat);
  auto rate = [&](const Timing& t) {
    return static_cast<double>(opt.steps) * static_cast<double>(t.particles) / t.median_s;
  };
  nlohmann::json out = {
      {"scene", loaded.scene.name},
      {"particles", full.particles},
      {"steps", opt.steps},
      {"threads", threads},
      {"wall_s", full.median_s},
      {"wall_s_runs", full.runs},
      {"particle_steps_per_s", rate(full)},
      {"rebuilds_per_step", full.rebuilds_per_step},
      {"contacts_per_particle", full.contacts_per_particle},
      // The state after the steps, to compare builds and machines: the same number on any
      // thread count, CPU and build (SPEC.md "the same numbers on every machine").
      {"state_hash", hex_hash(full.state_hash)},
      {"settle_wall_s", settle_s},
      {"settled_time", settled_time},
  };
  if (opt.effects_table) {
    const int evals = static_cast<int>(std::max<long long>(50, opt.steps / 2));
    const double np = static_cast<double>(full.particles);
    const double full_evals = force_evaluations_per_s(base, threads, evals, opt.repeat);
    nlohmann::json table = nlohmann::json::array();
    table.push_back({{"model", "full"},
                     {"particle_steps_per_s", rate(full)},
                     {"force_evaluations_particles_per_s", full_evals * np}});
    for (const char* name :
         {"rolling_friction", "tangential_damping", "normal_damping", "friction"}) {
      Scene s = base;
      const std::string n = name;
      if (n == "rolling_friction") s.effects.rolling_friction = false;
      if (n == "tangential_damping") s.effects.tangential_damping = false;
      if (n == "normal_damping") s.effects.normal_damping = false;
      if (n == "friction") s.effects.friction = false;
      const Timing t = time_variant(s, threads, opt.steps, opt.repeat);
      const double evals_per_s = force_evaluations_per_s(s, threads, evals, opt.repeat);
      // The share of the full model's force evaluation that the effect costs.
      table.push_back({{"model", "without " + n},
                       {"particle_steps_per_s", rate(t)},
                       {"force_evaluations_particles_per_s", evals_per_s * np},
                       {"cost_of_effect", 1.0 - full_evals / evals_per_s}});
    }
    if (base.material.normal_model != NormalModel::Hooke) {
      // The linear model in place of Hertz's, at its default stiffness (as long an impact).
      Scene s = base;
      s.material.normal_model = NormalModel::Hooke;
      s.material.normal_stiffness = HookeNormal::default_stiffness(s.material);
      const Timing t = time_variant(s, threads, opt.steps, opt.repeat);
      const double evals_per_s = force_evaluations_per_s(s, threads, evals, opt.repeat);
      // The share of the full model's force evaluation that the linear law saves.
      table.push_back({{"model", "normal_model hooke"},
                       {"particle_steps_per_s", rate(t)},
                       {"force_evaluations_particles_per_s", evals_per_s * np},
                       {"saving_vs_full", 1.0 - full_evals / evals_per_s}});
    }
    out["effects"] = table;
  }
  if (opt.averaging)
    out["averaging"] = time_averaging(loaded, base, threads, rate(full),
                                      full.median_s / static_cast<double>(opt.steps), opt.quiet);
  return out;
}

}  // namespace hopper
