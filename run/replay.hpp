// `hopper average RUN_DIR [--set averaging.KEY=VALUE]... [--out DIR]` (SPEC.md): the averaging
// of a finished run replayed over its stored snapshots with other settings, without running
// the simulation again.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sim/snapshot.hpp"

namespace hopper {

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
