// One run of a scene into a run directory (SPEC.md "A run directory"), as `hopper run` does it
// and as the service will: the simulation thread steps the stages and hands snapshots and
// series rows to the writers, and samples to the averaging thread (analysis/averager.hpp) that
// writes fields.h5. Writing output only reads the simulation.
//
// Also the replay of the averaging over a finished run (`hopper average`).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

struct RunOptions {
  std::string out_dir;
  int threads = 0;  // 0 = all cores
  // Called with the live status at least every `status_period` wall seconds and at the end.
  std::function<void(const RunStatus&)> on_status;
  double status_period = 0.5;
  const std::atomic<bool>* stop = nullptr;  // set to stop early (state "stopped")
  // While set, the simulation waits between steps (state "paused"; status.json and on_status
  // still updated every status_period); cleared, it goes on from the same step. Stopping a
  // paused run works.
  const std::atomic<bool>* pause = nullptr;
  // The averaging thread (when averaging.times is not empty): samples the queue holds before
  // the simulation waits for it, and a test hook called there with each sample.
  std::size_t averaging_queue = 4;
  std::function<void(const Snapshot&)> averaging_hook;
};

// Exit codes of `hopper run` (SPEC.md).
enum RunExit { kRunOk = 0, kRunInvalidScene = 2, kRunNumericalFailure = 3 };

// Runs to the end; returns the final status (state finished, failed or stopped). Throws
// SceneError / SourceError for a scene that cannot be set up (before anything is written
// but scene.json).
RunStatus run_scene(const LoadedScene& scene, const RunOptions& options);

int default_threads();

// `hopper average RUN_DIR [--set averaging.KEY=VALUE]... [--out DIR]` (SPEC.md): the averaging
// of a finished run replayed over its stored snapshots with other settings.
struct AverageOptions {
  std::string run_dir;
  std::string out_dir;            // where fields.h5 goes; "" = run_dir
  std::vector<std::string> sets;  // "averaging.KEY=VALUE", applied to RUN_DIR/scene.json
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const std::string&)> note;         // a line per frame written
  std::function<void(const Snapshot&)> averaging_hook;  // as RunOptions::averaging_hook
};

struct AverageResult {
  std::string fields_path;
  int frames_written = 0, frames_incomplete = 0, frames_skipped = 0;
  std::int64_t snapshots_used = 0;  // read from snapshots.h5 and handed to the averager
  bool stopped = false;
};

// Reads RUN_DIR/scene.json, applies the sets (only averaging.* keys; validated as a scene, so
// errors name the key) and feeds the stored snapshots of the discharge (those of
// RUN_DIR/snapshots.h5 nearest the sample grid, analysis/averager.hpp) in order to an Averager
// writing OUT_DIR/fields.h5. Throws SceneError for a bad or empty averaging (nothing written),
// std::runtime_error for a run directory without snapshots, or whose snapshots lack the
// contacts the asked fields need.
AverageResult average_run(const AverageOptions& options);

}  // namespace hopper
