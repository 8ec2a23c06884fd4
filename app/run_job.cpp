#include "app/run_job.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>

#include "analysis/averager.hpp"
#include "analysis/packing.hpp"
#include "io/fields_h5.hpp"
#include "io/snapshot_h5.hpp"
#include "render/render_queue.hpp"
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

// An Averager writing into DIR/fields.h5: the file is created here, before the first sample.
std::unique_ptr<Averager> make_averager(const std::string& dir, const AveragingSettings& settings,
                                        std::vector<double> times, double density,
                                        AveragerOptions base) {
  auto writer = std::make_shared<FieldsWriter>(
      (std::filesystem::path(dir) / "fields.h5").string(), settings.grid.r(), settings.grid.z(),
      FieldsFileAttributes{kernel_name(settings.kernel), settings.spatial_width,
                           settings.temporal_width, settings.sample_interval,
                           settings.azimuthal_samples, settings.symmetric_two_point,
                           settings.grid.spacing});
  FrameAttributes attributes;
  attributes.kernel = kernel_name(settings.kernel);
  attributes.spatial_width = settings.spatial_width;
  attributes.temporal_width = settings.temporal_width;
  attributes.sample_interval = settings.sample_interval;
  base.settings = settings;
  base.times = std::move(times);
  base.density = density;
  auto forward = std::move(base.on_frame);
  // Runs in the averager thread, which alone uses the writer.
  base.on_frame = [writer, attributes, forward](const AveragedFrame& f) mutable {
    attributes.requested_time = f.requested_time;
    attributes.samples = f.samples;
    attributes.complete = f.complete;
    writer->append(f.fields, attributes);
    if (forward) forward(f);
  };
  return std::make_unique<Averager>(std::move(base));
}

nlohmann::json averaging_status(const AveragerStatus& a) {
  return {{"waiting", a.waiting},
          {"frames_requested", a.frames_requested},
          {"frames_written", a.frames_written},
          {"frames_skipped", a.frames_skipped},
          {"queued", a.queued},
          {"held", a.held},
          {"samples", a.samples},
          {"wait_seconds", a.wait_seconds},
          {"busy_seconds", a.busy_seconds},
          {"last_frame_seconds", a.last_frame_seconds},
          {"done", a.done}};
}

// Whether the scene's discharge clock restarts when a later stage opens the orifice: then
// averaging.times count from that opening, and nothing before it is sampled.
bool opens_later(const Scene& scene) {
  for (std::size_t k = 0; k < scene.stages.size(); ++k) {
    if (scene.stages[k].open_orifice) return k > 0;
  }
  return false;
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
  // The render thread, when render.times asks for images and VTK files at some discharge times
  // (render/render_queue.hpp). The snapshot it draws from is stored too, so that the service
  // finds it again; snapshots.h5 is made for it even without regular snapshots.
  const RenderSettings render = render_settings(scene);
  std::unique_ptr<RenderQueue> renders;
  if (!render.times.empty()) renders = std::make_unique<RenderQueue>(opt.out_dir, render);
  std::size_t next_render = 0;
  std::optional<SnapshotWriter> snaps;
  if (scene.output.snapshot_interval > 0 || renders) {
    snaps.emplace((fs::path(opt.out_dir) / "snapshots.h5").string());
  }
  const double dt = scene.time_step;

  // The averaging thread, when averaging.times asks for frames. Samples are taken at the step
  // nearest each grid time (half a step either side), during the discharge only.
  std::unique_ptr<Averager> averager;
  std::optional<SampleClock> sample_clock;
  const double half_step = 0.5 * dt * (1 + 1e-6);
  const bool sample_after_opening = opens_later(scene);
  {
    if (!scene.averaging.times.empty()) {
      AveragerOptions ao;
      ao.queue_capacity = opt.averaging_queue;
      ao.match_tolerance = half_step;
      ao.before_sample = opt.averaging_hook;
      ao.stop = opt.stop;
      ao.threads = threads;
      if (renders) {
        // In the averager thread: a frame at a render.times entry goes to the render thread.
        ao.on_frame = [r = renders.get()](const AveragedFrame& f) {
          const std::vector<double>& rt = r->settings().times;
          if (std::any_of(rt.begin(), rt.end(),
                          [&](double t) { return std::abs(t - f.requested_time) < 1e-9; })) {
            r->push_fields(std::make_shared<const FieldFrame>(f.fields));
          }
        };
      }
      averager = make_averager(opt.out_dir, scene.averaging, scene.averaging.times,
                               scene.material.density, std::move(ao));
      sample_clock.emplace(averager->plan());
    }
  }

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
    if (averager) {
      const AveragerStatus a = averager->status();
      nlohmann::json& j = st.extra["averaging"] = averaging_status(a);
      // The keep-up ratio: averaging time over the run's wall time so far (below 1 it keeps up).
      j["busy_per_wall"] = st.wall_seconds > 0 ? a.busy_seconds / st.wall_seconds : 0.0;
    }
    if (renders) st.extra["render"] = to_json(renders->status());
  };
  // While the averager's queue is full (or at the end, while it finishes), status.json keeps
  // being written from here: "averaging.waiting" says the simulation waits.
  const auto publish_while_waiting = [&] {
    fill_status();
    publish(true);
  };
  // The snapshot of this step for snapshots.h5 and for the averager: one copy when both want
  // it and it carries what both need.
  auto output_step = [&](bool snap_due) {
    const bool sample_due = sample_clock && (!sample_after_opening || sim.orifice_open()) &&
                            sample_clock->due(sim.discharge_time(), half_step);
    std::shared_ptr<const Snapshot> written;
    if (snap_due && snaps && snap_every > 0) {
      written = std::make_shared<const Snapshot>(sim.snapshot(scene.output.contacts));
      snaps->append(*written);
    }
    // At a render.times entry (the step nearest it, during the discharge): a snapshot with
    // contacts (force_network, contacts_T.vtu), stored after a regular one of the same step.
    const bool render_due = renders && next_render < render.times.size() &&
                            (!sample_after_opening || sim.orifice_open()) &&
                            sim.discharge_time() >= render.times[next_render] - half_step;
    if (render_due) {
      while (next_render < render.times.size() &&
             render.times[next_render] <= sim.discharge_time() + half_step) {
        ++next_render;
      }
      if (!(written && written->has_contacts)) {
        written = std::make_shared<const Snapshot>(sim.snapshot(true));
        snaps->append(*written);
      }
      renders->push_snapshot(written);
    }
    if (!sample_due) return;
    const bool contacts = averager->needs_contacts();
    std::shared_ptr<const Snapshot> sample =
        written && (written->has_contacts || !contacts)
            ? written
            : std::make_shared<const Snapshot>(sim.snapshot(contacts));
    const double waited_before = averager->status().wait_seconds;
    averager->push(std::move(sample), publish_while_waiting, opt.status_period);
    if (averager->status().wait_seconds > waited_before) publish_while_waiting();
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

  // Paused: the state says so at once, then the status is refreshed every status_period (the
  // wall time keeps running) until resumed or stopped; polled every 20 ms.
  const auto wait_while_paused = [&] {
    st.state = "paused";
    fill_status();
    publish(true);
    auto last = clock::now();
    while (opt.pause->load() && !(opt.stop && opt.stop->load())) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (std::chrono::duration<double>(clock::now() - last).count() >= opt.status_period) {
        last = clock::now();
        fill_status();
        publish(true);
      }
    }
    st.state = "running";
    fill_status();
    publish(true);
  };

  series.append(series_row(sim, runner));
  std::size_t last_stage = runner.stage_index();
  try {
    output_step(true);
    fill_status();
    publish(true);
    while (!runner.done()) {
      if (opt.stop && opt.stop->load(std::memory_order_relaxed)) {
        st.state = "stopped";
        break;
      }
      if (opt.pause && opt.pause->load(std::memory_order_relaxed)) {
        wait_while_paused();
        continue;  // checks stop again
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
      output_step(snap_due);
      const auto now = clock::now();
      if (std::chrono::duration<double>(now - last_status).count() >= opt.status_period) {
        last_status = now;
        fill_status();
        publish(true);
      }
    }
  } catch (const NumericalFailure& e) {
    st.state = "failed";
    st.error = e.what();
  } catch (const AveragingError& e) {
    st.state = "failed";
    st.error = e.what();
  }
  // The averager computes the windows still open (cut by the end of the run) unless the run
  // was stopped; status.json goes on saying how far it is.
  if (averager) {
    try {
      if (st.state == "stopped") {
        averager->stop();
      } else {
        averager->finish(publish_while_waiting, opt.status_period);
        if (st.state == "running" && opt.stop && opt.stop->load()) st.state = "stopped";
      }
    } catch (const AveragingError& e) {
      st.state = "failed";
      if (st.error.empty()) st.error = e.what();
    }
  }
  // The images and files still queued are drawn; a failure among them is in status.json
  // ("render.errors") and does not fail the run.
  if (renders) renders->finish();
  if (st.state == "running") st.state = "finished";
  report_packing();
  fill_status();
  if (st.state == "finished") st.progress = 1.0;
  publish(true);
  return st;
}

AverageResult average_run(const AverageOptions& opt) {
  namespace fs = std::filesystem;
  const fs::path run_dir(opt.run_dir);
  const std::string out_dir = opt.out_dir.empty() ? opt.run_dir : opt.out_dir;
  if (!fs::is_directory(run_dir)) {
    throw std::runtime_error(opt.run_dir + ": not a run directory (no such directory)");
  }
  const fs::path scene_path = run_dir / "scene.json";
  if (!fs::exists(scene_path)) {
    throw std::runtime_error(opt.run_dir + ": not a run directory (no scene.json)");
  }
  nlohmann::json j = read_json_file(scene_path.string());
  for (const std::string& assignment : opt.sets) {
    const std::string key = assignment.substr(0, assignment.find('='));
    if (key.rfind("averaging.", 0) != 0) {
      throw SceneError(key,
                       "hopper average changes only averaging.* keys (the simulation is "
                       "not run again)");
    }
    apply_set(j, assignment);
  }
  // Validated as a whole scene, so that an error names the key as `hopper run` would.
  const LoadedScene loaded = parse_scene(j, opt.run_dir);
  const AveragingSettings& settings = loaded.scene.averaging;
  const std::vector<double>& times = settings.times;
  if (times.empty()) {
    throw SceneError("averaging.times",
                     "is empty: nothing to average (e.g. --set averaging.times=[10,20])");
  }

  const std::string snaps_path = (run_dir / "snapshots.h5").string();
  if (!fs::exists(snaps_path)) {
    throw std::runtime_error(
        snaps_path +
        ": no such file (the run stored no snapshots: output.snapshot_interval "
        "was 0)");
  }
  // The snapshots of the discharge: after the orifice opened, when a later stage opens it
  // (before that the discharge clock is the time since the start, which averaging.times do
  // not mean).
  std::vector<SnapshotInfo> infos = list_snapshots(snaps_path);
  if (opens_later(loaded.scene)) {
    std::erase_if(infos, [](const SnapshotInfo& i) { return i.discharge_time == i.time; });
  }
  const SamplePlan plan(times, settings);
  std::vector<double> dtimes;
  for (const SnapshotInfo& i : infos) dtimes.push_back(i.discharge_time);
  const std::vector<std::size_t> picked = select_stored_samples(plan, dtimes);

  const bool contacts = settings.fields.needs_contacts();
  std::shared_ptr<const Snapshot> first;
  if (!picked.empty()) {
    first = std::make_shared<const Snapshot>(read_snapshot(snaps_path, infos[picked[0]].key));
    if (contacts && !first->has_contacts) {
      throw std::runtime_error(
          snaps_path +
          ": the snapshots have no contacts (the run had output.contacts false), and stress, "
          "couple_stress and spin_supply need them: run again with output.contacts true, or "
          "average only the other fields, e.g. --set "
          "'averaging.fields=[\"density\",\"velocity\",\"angular_velocity\"]'");
    }
  }

  fs::create_directories(out_dir);
  AverageResult result;
  result.fields_path = (fs::path(out_dir) / "fields.h5").string();
  AveragerOptions ao;
  ao.queue_capacity = 2;
  ao.before_sample = opt.averaging_hook;
  ao.stop = opt.stop;
  ao.on_frame = [&opt](const AveragedFrame& f) {
    if (!opt.note) return;
    char line[160];
    std::snprintf(line, sizeof line, "frame at discharge time %g: %d snapshot%s%s",
                  f.requested_time, f.samples, f.samples == 1 ? "" : "s",
                  f.complete ? "" : " (window incomplete)");
    opt.note(line);
  };
  std::unique_ptr<Averager> averager =
      make_averager(out_dir, settings, times, loaded.scene.material.density, std::move(ao));
  for (std::size_t k = 0; k < picked.size(); ++k) {
    if (opt.stop && opt.stop->load()) break;
    std::shared_ptr<const Snapshot> s =
        k == 0 ? std::move(first)
               : std::make_shared<const Snapshot>(read_snapshot(snaps_path, infos[picked[k]].key));
    if (contacts && !s->has_contacts) {
      throw std::runtime_error(snaps_path + ": snapshot " + infos[picked[k]].key +
                               " has no contacts");
    }
    if (!averager->push(std::move(s))) break;
    ++result.snapshots_used;
  }
  result.stopped = opt.stop && opt.stop->load();
  if (result.stopped) {
    averager->stop();
  } else {
    averager->finish();
    result.stopped = opt.stop && opt.stop->load();
  }
  const AveragerStatus st = averager->status();
  result.frames_written = st.frames_written;
  result.frames_skipped = st.frames_skipped;
  for (const FieldFrameInfo& f : list_field_frames(result.fields_path)) {
    if (!f.complete) ++result.frames_incomplete;
  }
  return result;
}

}  // namespace hopper
