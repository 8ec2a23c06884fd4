#include "run/run.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <filesystem>
#include <memory>
#include <new>
#include <optional>
#include <thread>
#include <vector>

#include "io/checkpoint_h5.hpp"
#include "io/snapshot_h5.hpp"
#include "run/outputs/averaging_output.hpp"
#include "run/outputs/checkpoint_output.hpp"
#include "run/outputs/packing_output.hpp"
#include "run/outputs/render_output.hpp"
#include "run/outputs/series_output.hpp"
#include "run/outputs/snapshot_output.hpp"
#include "run/render_queue.hpp"
#include "run/stage_runner.hpp"
#include "sim/simulation.hpp"

namespace hopper {

int default_threads() { return std::max(1, omp_get_num_procs()); }

std::string checkpoint_path(const std::string& dir) {
  return (std::filesystem::path(dir) / "checkpoint.h5").string();
}

namespace {

namespace fs = std::filesystem;
using clock = std::chrono::steady_clock;

// The run's writers and threads, in the order they see each step (run/outputs/output.hpp);
// the checkpoint last, so that it is taken after the step's other outputs.
struct RunOutputs {
  std::optional<SnapshotWriter> snapshots;  // snapshots.h5, shared by snapshots and images
  std::unique_ptr<RenderQueue> renders;     // the render thread
  std::vector<std::unique_ptr<Output>> list;
  CheckpointOutput* checkpoint = nullptr;   // the last of the list
};

RunOutputs make_outputs(const Scene& scene, const RunOptions& opt, int threads,
                        const Checkpoint* from) {
  const fs::path dir(opt.out_dir);
  RunOutputs o;
  const RenderSettings render = render_settings(scene);
  if (!render.times.empty()) {
    o.renders = std::make_unique<RenderQueue>(opt.out_dir, render, 4, opt.stop);
  }
  // Made for the images' snapshots too, even without regular snapshots, so that the service
  // finds what they were drawn from.
  if (scene.output.snapshot_interval > 0 || o.renders) {
    const std::string path = (dir / "snapshots.h5").string();
    if (from) {
      o.snapshots.emplace(
          SnapshotWriter::reopen(path, static_cast<int>(from->integer("snapshots.count"))));
    } else {
      o.snapshots.emplace(path);
    }
  }
  if (scene.hopper) {
    o.list.push_back(
        std::make_unique<PackingOutput>(*scene.hopper, scene.material.density, from));
  }
  o.list.push_back(
      std::make_unique<SeriesOutput>((dir / "series.csv").string(), scene.output, from));
  if (scene.output.snapshot_interval > 0) {
    o.list.push_back(std::make_unique<SnapshotOutput>(*o.snapshots, scene.output, from));
  }
  if (o.renders) {
    o.list.push_back(
        std::make_unique<RenderOutput>(opt.out_dir, *o.snapshots, *o.renders, scene.time_step, from));
  }
  if (scene.averaging.wants_frames()) {
    AveragerOptions ao;
    ao.queue_capacity = opt.averaging_queue;
    ao.before_sample = opt.averaging_hook;
    ao.stop = opt.stop;
    ao.threads = threads;
    o.list.push_back(std::make_unique<AveragingOutput>(
        opt.out_dir, scene, std::move(ao), o.renders.get(), opt.status_period, from));
  }
  return o;
}

// The run, from its start or continued from a checkpoint.
RunStatus execute(const LoadedScene& loaded, const RunOptions& opt, const Checkpoint* from) {
  const Scene& scene = loaded.scene;
  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  Simulation sim = from ? Simulation(scene, from->sim, threads) : Simulation(scene, threads);
  StageRunner runner =
      from ? StageRunner(sim, scene.stages,
                         StageRunnerState{from->integer("stages.index"),
                                          from->number("stages.start"),
                                          from->integer("stages.start_step"),
                                          from->integer("stages.next_check_step")})
           : StageRunner(sim, scene.stages);
  RunOutputs outputs = make_outputs(scene, opt, threads, from);
  const bool discharge_later = opens_later(scene);

  RunStatus st;
  st.state = RunState::Running;
  const auto t0 = clock::now();
  // Wall time and particles advanced (step by step: the count falls as the hopper drains),
  // counting the processes a resumed run ran in before.
  const double earlier_wall = from ? from->number("run.wall_seconds") : 0.0;
  double particle_steps = from ? from->number("run.particle_steps") : 0.0;
  const std::int64_t resumes = from ? from->integer("run.resumes") + 1 : 0;
  const auto wall = [&] {
    return earlier_wall + std::chrono::duration<double>(clock::now() - t0).count();
  };
  const auto publish = [&] {
    st.stage = runner.stage_name();
    st.stage_index = static_cast<int>(runner.stage_index());
    st.time = sim.time();
    st.discharge_time = sim.discharge_time();
    st.step = sim.step_count();
    st.progress = st.state == RunState::Finished ? 1.0 : runner.progress();
    st.particles = static_cast<std::int64_t>(sim.particles().size());
    st.discharged = sim.discharged();
    st.wall_seconds = wall();
    if (st.wall_seconds > 0) st.particle_steps_per_s = particle_steps / st.wall_seconds;
    if (resumes > 0) st.extra["resumed"] = resumes;
    for (const auto& out : outputs.list) out->status(st);
    write_status(opt.out_dir, st);
    if (opt.on_status) opt.on_status(st);
  };
  // What a checkpoint holds: the simulation, the stages, the run's counters, every output's.
  const std::string scene_text = loaded.resolved.dump();
  const auto collect = [&] {
    Checkpoint c;
    c.scene = scene_text;
    c.sim = sim.state();
    const StageRunnerState r = runner.state();
    c.integers["stages.index"] = r.index;
    c.numbers["stages.start"] = r.stage_start;
    c.integers["stages.start_step"] = r.stage_start_step;
    c.integers["stages.next_check_step"] = r.next_check_step;
    c.numbers["run.wall_seconds"] = wall();
    c.numbers["run.particle_steps"] = particle_steps;
    c.integers["run.resumes"] = resumes;
    c.integers["snapshots.count"] = outputs.snapshots ? outputs.snapshots->count() : 0;
    for (const auto& out : outputs.list) out->save(c);
    return c;
  };
  outputs.list.push_back(std::make_unique<CheckpointOutput>(
      checkpoint_path(opt.out_dir), scene.output.checkpoint_interval, collect, from));
  outputs.checkpoint = static_cast<CheckpointOutput*>(outputs.list.back().get());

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
  // Whatever a layer throws ends the run as failed with a message, never with status.json left
  // saying running: a Failure says its kind; a file system error or no memory is input/output;
  // anything else is a fault of hopper's own, reported as such.
  // A directory being removed loses its files before itself: scene.json, there from the start,
  // gone says so as well.
  const std::string gone = " (the run directory " + opt.out_dir +
                           " is no longer there: was it deleted while the run ran?)";
  const auto run_dir_gone = [&] {
    std::error_code ec;
    return !fs::is_directory(opt.out_dir, ec) || !fs::exists(fs::path(opt.out_dir) / "scene.json", ec);
  };
  const auto fail_on = [&](std::exception_ptr error) {
    // An input/output failure whose run directory has gone says so: that is the cause.
    const bool dir_gone = run_dir_gone();
    try {
      std::rethrow_exception(error);
    } catch (const Failure& e) {
      if (e.kind == FailureKind::InputOutput && dir_gone) {
        fail(IoError(e.what() + gone));
      } else {
        fail(e);
      }
    } catch (const std::filesystem::filesystem_error& e) {
      fail(IoError(std::string(e.what()) +
                   (dir_gone ? gone : std::string(" (is the disk full?)"))));
    } catch (const std::bad_alloc&) {
      fail(IoError("out of memory (the scene needs more memory than the machine has: fewer "
                   "particles, or fewer held averaging samples)"));
    } catch (const std::exception& e) {
      fail(Failure(FailureKind::InputOutput,
                   std::string("internal error: ") + e.what() + " (please report it)"));
    } catch (...) {
      fail(Failure(FailureKind::InputOutput,
                   "internal error: an exception of an unknown type (please report it)"));
    }
  };

  // The disk: the run directory's budget and the free space left (run/disk_budget.hpp).
  const bool watch_disk = opt.disk.max_output_bytes > 0 || opt.disk.min_free_bytes > 0;
  bool disk_failed = false;
  auto last_disk_check = clock::now();
  const auto check_disk = [&] {
    if (!watch_disk) return;
    if (std::chrono::duration<double>(clock::now() - last_disk_check).count() <
        opt.disk_check_period) {
      return;
    }
    last_disk_check = clock::now();
    if (const std::optional<std::string> why = disk_problem(opt.out_dir, opt.disk)) {
      disk_failed = true;
      throw IoError(*why);
    }
  };

  try {
    // A resumed run's outputs have seen the checkpoint's step already.
    if (!from) look(true);
    publish();
    auto last_status = clock::now();
    while (!runner.done()) {
      if (opt.stop && opt.stop->load(std::memory_order_relaxed)) {
        st.state = RunState::Stopped;
        break;
      }
      check_disk();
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
  } catch (...) {
    fail_on(std::current_exception());
  }
  // A stopped run (or one that failed for the disk) ends at once: the render thread drops
  // what is queued first, so that nothing (the averaging thread handing it a frame) waits for
  // its drawing; a deleted one, or one out of disk, writes no checkpoint.
  const bool discarded = opt.discard && opt.discard->load();
  const bool abandon = st.state == RunState::Stopped || disk_failed || discarded;
  if (abandon && outputs.renders) outputs.renders->cancel();
  if (disk_failed || discarded) outputs.checkpoint->skip_final();
  // In the reverse order of the list: the checkpoint of a stopped run; the averager computes
  // the windows still open (unless the run was stopped) and hands their frames to the render
  // thread, which then draws what is still queued; the packing is measured if no stage opened
  // the orifice.
  for (auto it = outputs.list.rbegin(); it != outputs.list.rend(); ++it) {
    try {
      (*it)->finish(abandon || (opt.stop && opt.stop->load()), publish);
    } catch (...) {
      fail_on(std::current_exception());
    }
  }
  if (st.state == RunState::Running) {
    st.state = opt.stop && opt.stop->load() ? RunState::Stopped : RunState::Finished;
  }
  // A failure noticed while the directory was being removed: by now it is gone.
  if (st.state == RunState::Failed && st.failure == FailureKind::InputOutput &&
      st.error.find(gone) == std::string::npos && run_dir_gone()) {
    st.error += gone;
  }
  try {
    publish();
  } catch (...) {
    // The last status.json could not be written (the directory is gone, the disk is full): the
    // caller still gets the state.
    fail_on(std::current_exception());
    if (opt.on_status) opt.on_status(st);
  }
  return st;
}

}  // namespace

RunStatus run_scene(const LoadedScene& loaded, const RunOptions& opt) {
  fs::create_directories(opt.out_dir);
  write_json_file((fs::path(opt.out_dir) / "scene.json").string(), loaded.resolved);
  return execute(loaded, opt, nullptr);
}

RunStatus resume_run(const RunOptions& opt) {
  const std::string& dir = opt.out_dir;
  if (!fs::is_directory(dir)) throw IoError(dir + ": no such run directory");
  ParseOptions settings_only;  // the particles come from the checkpoint
  settings_only.read_particle_files = false;
  const fs::path scene_path = fs::path(dir) / "scene.json";
  if (!fs::exists(scene_path)) throw IoError(dir + ": not a run directory (no scene.json)");
  LoadedScene loaded = parse_scene(read_json_file(scene_path.string()), dir, settings_only);
  const Checkpoint c = read_checkpoint(checkpoint_path(dir));
  if (nlohmann::json::parse(c.scene) != loaded.resolved) {
    throw Failure(FailureKind::InvalidInput,
                  scene_path.string() + " is not the scene the checkpoint was taken of (it was "
                  "changed since): resume continues the run as it was started");
  }
  return execute(loaded, opt, &c);
}

}  // namespace hopper
