// `hopper bench`: times the simulation alone (no output) on a settled packing.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/scene_json.hpp"

namespace hopper {

struct BenchOptions {
  long long steps = 2000;
  int threads = 0;           // 0 = all cores
  int repeat = 3;            // timed repetitions; the median is reported
  bool effects_table = false;  // also time the model with each effect removed
  std::string settled;       // start from this snapshots.h5 (its last snapshot) instead of settling
  std::string save_settled;  // write the settled state here for later --settled runs
  bool quiet = false;
  // Also time the averaging (analysis/fields.hpp) of one frame at the scene's averaging
  // settings on the discharging packing: density alone, the scene's fields, and all fields,
  // each with the frame's full number of time samples.
  bool averaging = false;
};

// Settles the scene (runs the stages before the one that opens the orifice; untimed), opens
// the orifice, and times `steps` steps of discharge. Returns the JSON line it prints.
nlohmann::json run_bench(const LoadedScene& scene, const BenchOptions& options);

}  // namespace hopper
