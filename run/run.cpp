#include "run/run.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include "io/snapshot_h5.hpp"
#include "run/outputs/averaging_output.hpp"
#include "run/outputs/packing_output.hpp"
#include "run/outputs/render_output.hpp"
#include "run/outputs/series_output.hpp"
#include "run/outputs/snapshot_output.hpp"
#include "run/render_queue.hpp"
#include "run/stage_runner.hpp"
#include "sim/simulation.hpp"

namespace hopper {

int default_threads() { return std::max(1, omp_get_num_procs()); }

namespace {

using clock = std::chrono::steady_clock;

// The run's writers and threads, in the order they see each step (run/outputs/output.hpp).
struct RunOutputs {
  std::optional<SnapshotWriter> snapshots;  // snapshots.h5, shared by snapshots and images
  std::unique_ptr<RenderQueue> renders;     // the render thread
  std::vector<std::unique_ptr<Output>> list;
};

RunOutputs make_outputs(const Scene& scene, const RunOptions& opt, int threads) {
  namespace fs = std::filesystem;
  const fs::path dir(opt.out_dir);
  RunOutputs o;
  const RenderSettings render = render_settings(scene);
  if (!render.times.empty()) o.renders = std::make_unique<RenderQueue>(opt.out_dir, render);
  // Made for the images' snapshots too, even without regular snapshots, so that the service
  // finds what they were drawn from.
  if (scene.output.snapshot_interval > 0 || o.renders) {
    o.snapshots.emplace((dir / "snapshots.h5").string());
  }
  if (scene.hopper) {
    o.list.push_back(std::make_unique<PackingOutput>(*scene.hopper, scene.material.density));
  }
  o.list.push_back(std::make_unique<SeriesOutput>((dir / "series.csv").string(), scene.output));
  if (scene.output.snapshot_interval > 0) {
    o.list.push_back(std::make_unique<SnapshotOutput>(*o.snapshots, scene.output));
  }
  if (o.renders) o.list.push_back(std::make_unique<RenderOutput>(*o.snapshots, *o.renders));
  if (!scene.averaging.times.empty()) {
    AveragerOptions ao;
    ao.queue_capacity = opt.averaging_queue;
    ao.before_sample = opt.averaging_hook;
    ao.stop = opt.stop;
    ao.threads = threads;
    o.list.push_back(std::make_unique<AveragingOutput>(opt.out_dir, scene, std::move(ao),
                                                       o.renders.get(), opt.status_period));
  }
  return o;
}

}  // namespace

RunStatus run_scene(const LoadedScene& loaded, const RunOptions& opt) {
  namespace fs = std::filesystem;
  const Scene& scene = loaded.scene;
  fs::create_directories(opt.out_dir);
  write_json_file((fs::path(opt.out_dir) / "scene.json").string(), loaded.resolved);

  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  Simulation sim(scene, threads);
  StageRunner runner(sim, scene.stages);
  RunOutputs outputs = make_outputs(scene, opt, threads);
  const bool discharge_later = opens_later(scene);

  RunStatus st;
  st.state = RunState::Running;
  const auto t0 = clock::now();
  // Particles advanced, step by step (the count falls as the hopper drains).
  double particle_steps = 0;
  const auto publish = [&] {
    st.stage = runner.stage_name();
    st.stage_index = static_cast<int>(runner.stage_index());
    st.time = sim.time();
    st.discharge_time = sim.discharge_time();
    st.step = sim.step_count();
    st.progress = st.state == RunState::Finished ? 1.0 : runner.progress();
    st.particles = static_cast<std::int64_t>(sim.particles().size());
    st.discharged = sim.discharged();
    st.wall_seconds = std::chrono::duration<double>(clock::now() - t0).count();
    if (st.wall_seconds > 0) st.particle_steps_per_s = particle_steps / st.wall_seconds;
    for (const auto& out : outputs.list) out->status(st);
    write_status(opt.out_dir, st);
    if (opt.on_status) opt.on_status(st);
  };
  // Every output looks at the step: the start, or the step just taken.
  std::size_t last_stage = runner.stage_index();
  const auto look = [&](bool start) {
    StepClock c;
    c.step = sim.step_count();
    c.time = sim.time();
    if (!discharge_later || sim.orifice_open()) c.discharge_time = sim.discharge_time();
    c.dt = sim.dt();
    StepContext ctx(sim, runner, c);
    ctx.start = start;
    ctx.stage_changed = runner.stage_index() != last_stage;
    ctx.last = runner.done();
    ctx.publish = publish;
    last_stage = runner.stage_index();
    for (const auto& out : outputs.list) out->step(ctx);
  };
  // Paused: the state says so at once, then the status is refreshed every status_period (the
  // wall time keeps running) until resumed or stopped; polled every 20 ms.
  const auto wait_while_paused = [&] {
    st.state = RunState::Paused;
    publish();
    auto last = clock::now();
    while (opt.pause->load() && !(opt.stop && opt.stop->load())) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (std::chrono::duration<double>(clock::now() - last).count() >= opt.status_period) {
        last = clock::now();
        publish();
      }
    }
    st.state = RunState::Running;
    publish();
  };
  const auto fail = [&](const Failure& e) {
    st.state = RunState::Failed;
    if (st.error.empty()) st.error = e.what();
    if (!st.failure) st.failure = e.kind;
  };

  try {
    look(true);
    publish();
    auto last_status = clock::now();
    while (!runner.done()) {
      if (opt.stop && opt.stop->load(std::memory_order_relaxed)) {
        st.state = RunState::Stopped;
        break;
      }
      if (opt.pause && opt.pause->load(std::memory_order_relaxed)) {
        wait_while_paused();
        continue;  // checks stop again
      }
      const std::size_t stepped = sim.particles().size();
      runner.step();
      particle_steps += static_cast<double>(stepped);
      look(false);
      if (std::chrono::duration<double>(clock::now() - last_status).count() >=
          opt.status_period) {
        last_status = clock::now();
        publish();
      }
    }
  } catch (const Failure& e) {
    fail(e);
  }
  // In the reverse order of the list: the averager computes the windows still open (unless the
  // run was stopped) and hands their frames to the render thread, which then draws what is
  // still queued; the packing is measured if no stage opened the orifice.
  for (auto it = outputs.list.rbegin(); it != outputs.list.rend(); ++it) {
    const auto& out = *it;
    try {
      out->finish(st.state == RunState::Stopped, publish);
    } catch (const Failure& e) {
      fail(e);
    }
  }
  if (st.state == RunState::Running) {
    st.state = opt.stop && opt.stop->load() ? RunState::Stopped : RunState::Finished;
  }
  publish();
  return st;
}

}  // namespace hopper
