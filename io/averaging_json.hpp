// The averaging settings of a scene (SPEC.md `averaging`) from its resolved JSON
// (LoadedScene::resolved["averaging"], where io/scene_json.cpp has checked every key and filled
// in every default).
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "analysis/fields.hpp"

namespace hopper {

// The averaging section of a resolved scene ({} when it has none).
const nlohmann::json& averaging_json(const nlohmann::json& resolved_scene);

// A key that is absent keeps AveragingSettings's default. Throws SceneError naming the key
// ("averaging.grid.spacing") when a value has the wrong type or is out of range, as a resolved
// scene never has.
AveragingSettings averaging_from_json(const nlohmann::json& resolved_averaging);

// averaging.times: the discharge times to average at, sorted, duplicates removed ([] when
// absent). Throws SceneError naming the key for an entry that is not a finite number >= 0.
std::vector<double> averaging_times(const nlohmann::json& resolved_averaging);

}  // namespace hopper
