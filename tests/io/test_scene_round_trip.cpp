// The typed scene (scene/, io/scene_json.*): every bundled scene and an example of every key of
// SPEC.md's scene parse to a Scene, and the resolved JSON parses back to the same Scene (every
// section compared, operator==) and the same JSON; the typed sections hold what the JSON says.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "io/scene_json.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

void expect_round_trip(const json& j, const std::string& base_dir, const std::string& what) {
  const LoadedScene first = parse_scene(j, base_dir);
  const LoadedScene second = parse_scene(first.resolved, base_dir);
  EXPECT_TRUE(first.scene == second.scene) << what;
  EXPECT_EQ(first.resolved, second.resolved) << what;
}

TEST(SceneRoundTrip, EveryBundledScene) {
  int n = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(std::string(HOPPER_SOURCE_DIR) + "/scenes")) {
    if (e.path().extension() != ".json") continue;
    std::ifstream in(e.path());
    const json j = json::parse(in);
    expect_round_trip(j, e.path().parent_path().string(), e.path().filename().string());
    ++n;
  }
  EXPECT_GE(n, 2);
}

// SPEC.md's --set examples on the small preset.
TEST(SceneRoundTrip, SpecSetExamples) {
  const std::string path = std::string(HOPPER_SOURCE_DIR) + "/scenes/hopper-small.json";
  const LoadedScene l = load_scene_file(
      path, {"time_step=0.0005", "hopper.diameter=10", "stages.1.duration=30",
             "stages.1.until=null", "stages.1.max_duration=null", "stages.1.min_duration=null"});
  EXPECT_EQ(l.scene.time_step, 0.0005);
  EXPECT_EQ(l.scene.stages[1].duration, 30.0);
  expect_round_trip(l.resolved, fs::path(path).parent_path().string(), "with --set");
}

// An example of every key SPEC.md's scene names, in two scenes (a hopper with a fill; explicit
// walls with a particle list), and a text particle file.
TEST(SceneRoundTrip, EverySpecKey) {
  const json hopper = json::parse(R"({
    "name": "every key", "description": "SPEC.md's keys", "seed": 42, "time_step": 0.0008,
    "gravity": [0.01, 0, -1],
    "material": {"normal_model": "hertz", "density": 2, "youngs_modulus": 40000,
                 "poisson_ratio": 0.25, "friction": 0.5, "rolling_friction": 0.002,
                 "rolling_stiffness": 0.5, "normal_damping": 0.2, "tangential_damping": 0.1},
    "hopper": {"diameter": 8, "orifice_diameter": 3, "height": 30, "wall_friction": 0.4},
    "particles": {"fill": {"count": 300, "diameter_min": 0.7, "diameter_max": 0.9,
                           "initial_speed": 0.2, "volume_fraction": 0.25}},
    "removal_z": -4,
    "stages": [{"name": "fill", "duration": 2},
               {"name": "settle", "until": {"kinetic_energy_below": 1e-4}, "max_duration": 30},
               {"name": "discharge", "open_orifice": true, "until": {"kinetic_energy_below": 1e-5},
                "min_duration": 5, "max_duration": 100}],
    "output": {"snapshot_interval": 2, "contacts": true, "series_interval": 0.2},
    "averaging": {"kernel": "lucy", "spatial_width": 3, "temporal_width": 1, "sample_interval": 0.25,
                  "grid": {"r_max": 4, "z_min": -1, "z_max": 20, "spacing": 0.25},
                  "azimuthal_samples": 8, "times": [20, 10, 10], "fields": ["stress", "density"],
                  "symmetric_two_point": true},
    "render": {"times": [12, 5], "images": ["stress_rz", "particles"], "width": 640, "height": 480,
               "color_by": "height"},
    "effects": {"rolling_friction": false}
  })");
  expect_round_trip(hopper, "", "hopper");
  const Scene s = parse_scene(hopper, "").scene;
  // The typed sections say what the JSON says, sorted where the spec sorts.
  EXPECT_EQ(s.description, "SPEC.md's keys");
  EXPECT_EQ(s.averaging.kernel, KernelKind::Lucy);
  EXPECT_EQ(s.averaging.times, (std::vector<double>{10, 20}));
  EXPECT_TRUE(s.averaging.fields == (FieldSelection{true, false, false, true, false, false}));
  EXPECT_EQ(s.averaging.grid.z_min, -1);
  EXPECT_EQ(s.averaging.azimuthal_samples, 8);
  EXPECT_TRUE(s.averaging.symmetric_two_point);
  EXPECT_EQ(s.render.times, (std::vector<double>{5, 12}));
  EXPECT_EQ(s.render.images, (std::vector<std::string>{"particles", "stress_rz"}));  // SPEC order
  EXPECT_EQ(s.render.width, 640);
  EXPECT_EQ(s.render.color_by, "height");
  EXPECT_FALSE(s.effects.rolling_friction);
  EXPECT_EQ(s.walls.size(), 2u);  // the hopper's cylinder and bottom

  const json walls = json::parse(R"({
    "walls": [{"type": "plane", "point": [0, 0, -1], "normal": [0, 0, 2], "friction": 0.3},
              {"type": "cylinder", "radius": 6, "z_min": -1, "z_max": 12},
              {"type": "bottom", "z": -1, "orifice_radius": 1.5}],
    "particles": {"list": [{"position": [0, 0, 1], "diameter": 1},
                           {"position": [2, 0, 1], "diameter": 0.8, "velocity": [0, 0, -1],
                            "angular_velocity": [0, 1, 0]}]},
    "stages": [{"duration": 1}]
  })");
  expect_round_trip(walls, "", "walls");
  const Scene w = parse_scene(walls, "").scene;
  EXPECT_EQ(w.averaging.grid.z_max, w.averaging.grid.z_min + 10) << "no hopper: 10 above z_min";

  test::TempDir dir("hopper_round_trip");
  {
    std::ofstream f(dir.path() / "packing.txt");
    f << "x y z diameter\n0 0 1 1\n1.5 0 1 0.9\n";
  }
  json file = walls;
  file["particles"] = {{"file", "packing.txt"}};
  expect_round_trip(file, dir.path().string(), "text file");
  EXPECT_EQ(parse_scene(file, dir.path().string()).scene.particles.list.size(), 2u);
}

}  // namespace
}  // namespace hopper
