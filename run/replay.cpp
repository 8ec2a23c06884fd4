#include "run/replay.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "analysis/averager.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "run/outputs/averaging_output.hpp"

namespace hopper {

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
  if (!settings.wants_frames()) {
    throw SceneError("averaging.times",
                     "is empty and averaging.every not given: nothing to average (e.g. --set "
                     "averaging.times=[10,20] or --set averaging.every=2)");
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
  std::vector<double> dtimes;
  for (const SnapshotInfo& i : infos) dtimes.push_back(i.discharge_time);
  // The end of the stored discharge bounds the frames of averaging.every.
  const double end = dtimes.empty() ? -INFINITY : dtimes.back();
  const SamplePlan plan(settings, end);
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
  ao.until = end;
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
      make_fields_averager(out_dir, settings, loaded.scene.material.density, std::move(ao));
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
    averager->finish({}, 0.5, end);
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
