// One run of a scene into a run directory (SPEC.md "A run directory"), as `hopper run` does it
// and as the service will: the simulation thread steps the stages and hands snapshots and
// series rows to the writers. Writing output only reads the simulation.
#pragma once

#include <atomic>
#include <functional>
#include <string>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"

namespace hopper {

struct RunOptions {
  std::string out_dir;
  int threads = 0;  // 0 = all cores
  // Called with the live status at least every `status_period` wall seconds and at the end.
  std::function<void(const RunStatus&)> on_status;
  double status_period = 0.5;
  const std::atomic<bool>* stop = nullptr;  // set to stop early (state "stopped")
};

// Exit codes of `hopper run` (SPEC.md).
enum RunExit { kRunOk = 0, kRunInvalidScene = 2, kRunNumericalFailure = 3 };

// Runs to the end; returns the final status (state finished, failed or stopped). Throws
// SceneError / SourceError for a scene that cannot be set up (before anything is written
// but scene.json).
RunStatus run_scene(const LoadedScene& scene, const RunOptions& options);

int default_threads();

}  // namespace hopper
