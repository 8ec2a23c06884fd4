// Scene JSON: types, ranges, defaults, the hopper shorthand, particle sources, effects, --set.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// A hopper of diameter 10 filled with 100 particles: the smallest scene most tests vary.
json hopper_scene() {
  return json::parse(R"({
    "hopper": {"diameter": 10, "orifice_diameter": 4},
    "particles": {"fill": {"count": 100}},
    "stages": [{"duration": 1}]
  })");
}

// Two particles in open space: no hopper, no walls.
json list_scene() {
  return json::parse(R"({
    "particles": {"list": [{"position": [0, 0, 1], "diameter": 1},
                           {"position": [2, 0, 3], "diameter": 0.8, "velocity": [1, 0, 0]}]},
    "stages": [{"duration": 1}]
  })");
}

json with(json j, const std::vector<std::string>& sets) {
  for (const std::string& s : sets) apply_set(j, s);
  return j;
}

// The SceneError parse_scene throws; a test failure if it accepts the scene.
SceneError error_of(const json& j, const std::string& base_dir = "") {
  try {
    parse_scene(j, base_dir);
  } catch (const SceneError& e) {
    return e;
  }
  ADD_FAILURE() << "scene was accepted: " << j.dump();
  return SceneError("<accepted>", "");
}

void expect_refused(const json& j, const std::string& key_path, const std::string& fragment = "") {
  const SceneError e = error_of(j);
  EXPECT_EQ(e.key_path, key_path) << e.what();
  EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
      << "message \"" << e.what() << "\" lacks \"" << fragment << "\"";
  EXPECT_EQ(std::string(e.what()).rfind(key_path + ": ", 0), 0u) << e.what();
}

// A fresh directory under the system temp directory, removed afterwards.
class SceneFiles : public ::testing::Test {
 protected:
  std::string write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }

  const test::TempDir temp_{"hopper_scene_json"};
  const fs::path dir_ = temp_.path();
};

// ---------------------------------------------------------------------------------------------
// Defaults and the resolved scene

TEST(SceneJson, MinimalSceneGetsTheDefaultsOfSceneHpp) {
  const LoadedScene l = parse_scene(hopper_scene(), "");
  const Scene& s = l.scene;
  const Scene defaults;
  EXPECT_EQ(s.name, "scene");
  EXPECT_EQ(s.seed, 1u);
  EXPECT_DOUBLE_EQ(s.time_step, 0.001);
  EXPECT_EQ(s.gravity, (Vec3Array{0, 0, -1}));
  EXPECT_DOUBLE_EQ(s.removal_z, -5);
  EXPECT_DOUBLE_EQ(s.material.density, 6 / std::numbers::pi);
  EXPECT_DOUBLE_EQ(s.material.youngs_modulus, 50000);
  EXPECT_DOUBLE_EQ(s.material.poisson_ratio, 0.3);
  EXPECT_DOUBLE_EQ(s.material.friction, 0.6);
  EXPECT_DOUBLE_EQ(s.material.rolling_friction, 0.001);
  EXPECT_DOUBLE_EQ(s.material.rolling_stiffness, defaults.material.rolling_stiffness);
  EXPECT_DOUBLE_EQ(s.material.normal_damping, 0.3);
  EXPECT_DOUBLE_EQ(s.material.tangential_damping, 0.3);
  ASSERT_TRUE(s.hopper.has_value());
  EXPECT_DOUBLE_EQ(s.hopper->wall_friction, 0.5);
  EXPECT_EQ(s.particles.kind, SourceKind::Fill);
  EXPECT_EQ(s.particles.fill.count, 100);
  EXPECT_DOUBLE_EQ(s.particles.fill.diameter_min, 0.8);
  EXPECT_DOUBLE_EQ(s.particles.fill.diameter_max, 1.0);
  EXPECT_DOUBLE_EQ(s.particles.fill.initial_speed, 0);
  EXPECT_DOUBLE_EQ(s.particles.fill.volume_fraction, 0.3);
  ASSERT_EQ(s.stages.size(), 1u);
  EXPECT_EQ(s.stages[0].name, "stage0");
  EXPECT_FALSE(s.stages[0].open_orifice);
  EXPECT_DOUBLE_EQ(s.output.snapshot_interval, 1);
  EXPECT_FALSE(s.output.contacts);
  EXPECT_DOUBLE_EQ(s.output.series_interval, 0.1);
}

TEST(SceneJson, ResolvedHoldsEveryKeyWithItsDefault) {
  const json r = parse_scene(hopper_scene(), "").resolved;
  for (const char* key :
       {"name", "seed", "time_step", "gravity", "material", "hopper", "particles", "removal_z",
        "stages", "output", "averaging", "render", "effects", "preset", "description"}) {
    EXPECT_TRUE(r.contains(key)) << key;
  }
  EXPECT_EQ(r["walls"], json::array());
  EXPECT_EQ(r["material"].size(), 9u);  // with normal_model (SPEC.md)
  EXPECT_EQ(r["material"]["normal_model"], "hertz");
  EXPECT_EQ(r["hopper"].size(), 4u);
  EXPECT_EQ(r["particles"]["fill"].size(), 5u);
  EXPECT_EQ(r["output"].size(), 4u);  // with checkpoint_interval
  EXPECT_DOUBLE_EQ(r["output"]["checkpoint_interval"].get<double>(), 1);  // = snapshot_interval
  EXPECT_EQ(r["stages"][0]["name"], "stage0");
  EXPECT_EQ(r["stages"][0]["open_orifice"], false);
  EXPECT_EQ(r["averaging"]["kernel"], "sb");
  EXPECT_DOUBLE_EQ(r["averaging"]["spatial_width"].get<double>(), 4);
  EXPECT_DOUBLE_EQ(r["averaging"]["temporal_width"].get<double>(), 4);
  EXPECT_DOUBLE_EQ(r["averaging"]["sample_interval"].get<double>(), 0.5);
  EXPECT_EQ(r["averaging"]["azimuthal_samples"], 0);  // the continuous average
  EXPECT_EQ(r["averaging"]["times"], json::array());
  EXPECT_EQ(r["averaging"]["fields"].size(), 6u);
  EXPECT_EQ(r["averaging"]["symmetric_two_point"], false);
  EXPECT_DOUBLE_EQ(r["averaging"]["grid"]["r_max"].get<double>(), 5);  // hopper D/2
  EXPECT_DOUBLE_EQ(r["averaging"]["grid"]["z_min"].get<double>(), 0);
  EXPECT_DOUBLE_EQ(r["averaging"]["grid"]["z_max"].get<double>(),
                   r["hopper"]["height"].get<double>());
  EXPECT_DOUBLE_EQ(r["averaging"]["grid"]["spacing"].get<double>(), 0.5);
  EXPECT_EQ(r["render"]["times"], json::array());
  EXPECT_EQ(r["render"]["images"], json::array());
  EXPECT_EQ(r["render"]["width"], 1024);
  EXPECT_EQ(r["render"]["height"], 768);
  EXPECT_EQ(r["render"]["color_by"], "speed");
  EXPECT_EQ(r["effects"].size(), 6u);
}

void expect_round_trip(const json& j, const std::string& base_dir = "") {
  const LoadedScene first = parse_scene(j, base_dir);
  const LoadedScene second = parse_scene(first.resolved, base_dir);
  EXPECT_EQ(second.resolved, first.resolved) << first.resolved.dump(2);
  const Scene& a = first.scene;
  const Scene& b = second.scene;
  EXPECT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t i = 0; i < std::min(a.walls.size(), b.walls.size()); ++i) {
    EXPECT_EQ(a.walls[i].type, b.walls[i].type);
    EXPECT_EQ(a.walls[i].normal, b.walls[i].normal);
    EXPECT_EQ(a.walls[i].radius, b.walls[i].radius);
    EXPECT_EQ(a.walls[i].z_max, b.walls[i].z_max);
    EXPECT_EQ(a.walls[i].orifice_radius, b.walls[i].orifice_radius);
  }
  EXPECT_EQ(a.hopper.has_value(), b.hopper.has_value());
  if (a.hopper && b.hopper) {
    EXPECT_EQ(a.hopper->height, b.hopper->height);
  }
  EXPECT_EQ(a.particles.list.size(), b.particles.list.size());
  EXPECT_EQ(a.particles.file, b.particles.file);
  EXPECT_EQ(a.effects.friction, b.effects.friction);
  EXPECT_EQ(a.effects.rolling_friction, b.effects.rolling_friction);
  EXPECT_EQ(a.effects.walls, b.effects.walls);
  EXPECT_EQ(a.stages.size(), b.stages.size());
}

TEST(SceneJson, ResolvedRoundTripsForAHopperFill) {
  expect_round_trip(hopper_scene());
  expect_round_trip(with(hopper_scene(), {R"(effects={"rolling_friction": false})",
                                          "material.friction=0", "hopper.wall_friction=0"}));
}

TEST(SceneJson, ResolvedRoundTripsForAListWithWalls) {
  json j = list_scene();
  j["walls"] = json::parse(R"([{"type": "plane", "point": [0, 0, 0], "normal": [1, 1, 0]},
                              {"type": "cylinder", "radius": 3, "z_max": 7},
                              {"type": "bottom", "z": -1, "orifice_radius": 1}])");
  j["stages"] = json::parse(R"([{"name": "settle", "until": {"kinetic_energy_below": 1e-6},
                               "max_duration": 50}, {"open_orifice": true, "duration": 5}])");
  expect_round_trip(j);
}

TEST_F(SceneFiles, ResolvedRoundTripsForAFileFromAnotherDirectory) {
  write("p.txt", "0 0 1 1\n2 0 1 1\n");
  json j = list_scene();
  j["particles"] = {{"file", "p.txt"}};
  const LoadedScene first = parse_scene(j, dir_.string());
  // The resolved path is absolute, so the resolved scene reads the same file from anywhere.
  const LoadedScene second = parse_scene(first.resolved, "/");
  EXPECT_EQ(second.resolved, first.resolved);
  EXPECT_EQ(second.scene.particles.list.size(), 2u);
}

TEST(SceneJson, PresetAndDescriptionAreAccepted) {
  const LoadedScene l = parse_scene(
      with(hopper_scene(),
           {"preset=paper_hopper", R"(description="the paper's hopper")", "name=run 1"}),
      "");
  EXPECT_EQ(l.scene.preset, "paper_hopper");
  EXPECT_EQ(l.scene.name, "run 1");
  EXPECT_EQ(l.resolved["description"], "the paper's hopper");
  expect_refused(with(hopper_scene(), {"description=3"}), "description", "expected a string");
  expect_refused(with(hopper_scene(), {"preset=[1]"}), "preset", "expected a string");
}

// ---------------------------------------------------------------------------------------------
// Unknown keys, types, finiteness

TEST(SceneJson, UnknownTopLevelKeyIsNamed) {
  json j = hopper_scene();
  j["partciles"] = 1;
  expect_refused(j, "partciles", "unknown key (did you mean \"particles\"?)");
  j = hopper_scene();
  j["zzz"] = 1;
  expect_refused(j, "zzz", "unknown key; allowed here: name, seed");
}

TEST(SceneJson, UnknownNestedKeyNamesTheFullPath) {
  const SceneError e = error_of(with(hopper_scene(), {"material.frction=0.2"}));
  EXPECT_EQ(e.key_path, "material.frction");
  EXPECT_EQ(std::string(e.what()).rfind("material.frction: unknown key", 0), 0u) << e.what();
  expect_refused(with(hopper_scene(), {"stages.0.duraton=3"}), "stages.0.duraton", "unknown key");
  expect_refused(with(hopper_scene(), {"particles.fill.cont=3"}), "particles.fill.cont",
                 "unknown key");
  expect_refused(with(hopper_scene(), {"averaging.grid.rmax=3"}), "averaging.grid.rmax",
                 "unknown key");
  expect_refused(with(hopper_scene(), {"effects.spin=false"}), "effects.spin", "unknown key");
}

TEST(SceneJson, WrongTypeNamesThePathAndTheExpectedType) {
  expect_refused(with(hopper_scene(), {"material.friction=high"}), "material.friction",
                 "expected a number, got string \"high\"");
  expect_refused(with(hopper_scene(), {"gravity=[0, -1]"}), "gravity",
                 "expected an array of 3 numbers, got array [0,-1]");
  expect_refused(with(hopper_scene(), {"gravity=[0, 0, \"down\"]"}), "gravity.2",
                 "expected a number");
  expect_refused(with(hopper_scene(), {"name=7"}), "name", "expected a string, got number 7");
  expect_refused(with(hopper_scene(), {"stages.0.open_orifice=yes"}), "stages.0.open_orifice",
                 "expected true or false");
  expect_refused(with(hopper_scene(), {"material=3"}), "material", "expected an object");
  expect_refused(with(hopper_scene(), {"stages={}"}), "stages", "expected an array");
  expect_refused(with(hopper_scene(), {"output.contacts=1"}), "output.contacts",
                 "expected true or false");
  expect_refused(json::array(), "scene", "expected an object");
}

TEST(SceneJson, NonFiniteNumbersAreRefused) {
  json j = hopper_scene();
  j["time_step"] = std::nan("");
  expect_refused(j, "time_step", "must be a finite number, got NaN");
  j = hopper_scene();
  j["gravity"] = {0, 0, -std::numeric_limits<double>::infinity()};
  expect_refused(j, "gravity.2", "must be a finite number, got -inf");
  j = hopper_scene();
  j["removal_z"] = std::numeric_limits<double>::infinity();
  expect_refused(j, "removal_z", "finite");
  j = hopper_scene();
  j["material"]["friction"] = std::nan("");
  expect_refused(j, "material.friction", "finite");
  j = list_scene();
  j["particles"]["list"][0]["position"][0] = std::nan("");
  expect_refused(j, "particles.list.0.position.0", "finite");
  EXPECT_DOUBLE_EQ(parse_scene(with(hopper_scene(), {"removal_z=-20"}), "").scene.removal_z, -20);
}

TEST(SceneJson, NullMeansAbsent) {
  const LoadedScene l = parse_scene(with(hopper_scene(), {"time_step=null"}), "");
  EXPECT_DOUBLE_EQ(l.scene.time_step, 0.001);
}

// ---------------------------------------------------------------------------------------------
// Ranges: each key with a value just outside its range, and one just inside.

struct RangeCase {
  const char* set;
  const char* key_path;  // "" = accepted
};

class SceneRanges : public ::testing::TestWithParam<RangeCase> {};

TEST_P(SceneRanges, RefusedOrAccepted) {
  const RangeCase c = GetParam();
  const json j = with(hopper_scene(), {c.set});
  if (std::string(c.key_path).empty()) {
    EXPECT_NO_THROW(parse_scene(j, "")) << c.set;
  } else {
    expect_refused(j, c.key_path, "must be");
  }
}

INSTANTIATE_TEST_SUITE_P(
    Scene, SceneRanges,
    ::testing::Values(
        RangeCase{"time_step=0", "time_step"}, RangeCase{"time_step=1e-6", ""},
        RangeCase{"seed=-1", "seed"}, RangeCase{"seed=1.5", "seed"}, RangeCase{"seed=0", ""},
        RangeCase{"seed=12345678901", ""}, RangeCase{"material.density=0", "material.density"},
        RangeCase{"material.youngs_modulus=-1", "material.youngs_modulus"},
        RangeCase{"material.youngs_modulus=1e7", ""},
        RangeCase{"material.poisson_ratio=0.7", "material.poisson_ratio"},
        RangeCase{"material.poisson_ratio=0.5", "material.poisson_ratio"},
        RangeCase{"material.poisson_ratio=-1", "material.poisson_ratio"},
        RangeCase{"material.poisson_ratio=-0.99", ""}, RangeCase{"material.poisson_ratio=0.49", ""},
        RangeCase{"material.friction=-0.1", "material.friction"},
        RangeCase{"material.friction=0", ""},
        RangeCase{"material.rolling_friction=-1e-3", "material.rolling_friction"},
        RangeCase{"material.rolling_friction=0", ""},
        RangeCase{"material.rolling_stiffness=-1", "material.rolling_stiffness"},
        RangeCase{"material.rolling_stiffness=0", ""},
        RangeCase{"material.normal_damping=-0.3", "material.normal_damping"},
        RangeCase{"material.normal_damping=0", ""},
        RangeCase{"material.tangential_damping=-0.3", "material.tangential_damping"},
        RangeCase{"material.tangential_damping=0", ""},
        RangeCase{"hopper.diameter=0", "hopper.diameter"},
        RangeCase{"hopper.orifice_diameter=10", "hopper.orifice_diameter"},
        RangeCase{"hopper.orifice_diameter=-1", "hopper.orifice_diameter"},
        RangeCase{"hopper.orifice_diameter=0", ""}, RangeCase{"hopper.orifice_diameter=9.9", ""},
        RangeCase{"hopper.height=0", "hopper.height"}, RangeCase{"hopper.height=30", ""},
        RangeCase{"hopper.wall_friction=-0.5", "hopper.wall_friction"},
        RangeCase{"hopper.wall_friction=0", ""},
        RangeCase{"particles.fill.count=0", "particles.fill.count"},
        RangeCase{"particles.fill.count=2.5", "particles.fill.count"},
        RangeCase{"particles.fill.count=1", ""}, RangeCase{"particles.fill.count=1e3", ""},
        RangeCase{"particles.fill.diameter_min=0", "particles.fill.diameter_min"},
        RangeCase{"particles.fill.diameter_max=10", "particles.fill.diameter_max"},
        RangeCase{"particles.fill.initial_speed=-1", "particles.fill.initial_speed"},
        RangeCase{"particles.fill.initial_speed=2", ""},
        RangeCase{"particles.fill.volume_fraction=0", "particles.fill.volume_fraction"},
        RangeCase{"particles.fill.volume_fraction=0.51", "particles.fill.volume_fraction"},
        RangeCase{"particles.fill.volume_fraction=0.5", ""},
        RangeCase{"stages.0.duration=0", "stages.0.duration"},
        RangeCase{"output.snapshot_interval=-1", "output.snapshot_interval"},
        RangeCase{"output.snapshot_interval=0", ""},
        RangeCase{"output.series_interval=0", "output.series_interval"},
        RangeCase{"output.series_interval=0.01", ""},
        RangeCase{"averaging.spatial_width=0", "averaging.spatial_width"},
        RangeCase{"averaging.temporal_width=-1", "averaging.temporal_width"},
        RangeCase{"averaging.temporal_width=0", ""},
        RangeCase{"averaging.sample_interval=0", "averaging.sample_interval"},
        RangeCase{"averaging.grid.r_max=0", "averaging.grid.r_max"},
        RangeCase{"averaging.grid.z_max=-1", "averaging.grid.z_max"},
        RangeCase{"averaging.grid.z_min=100", "averaging.grid.z_max"},
        RangeCase{"averaging.grid.spacing=0", "averaging.grid.spacing"},
        RangeCase{"averaging.azimuthal_samples=-1", "averaging.azimuthal_samples"},
        RangeCase{"averaging.azimuthal_samples=0", ""},
        RangeCase{"averaging.azimuthal_samples=1", ""},
        RangeCase{"averaging.times=[1, -2]", "averaging.times.1"},
        RangeCase{"averaging.times=[0, 2.5]", ""}, RangeCase{"render.times=[-1]", "render.times.0"},
        RangeCase{"averaging.every=0", "averaging.every"},
        RangeCase{"averaging.every=-2", "averaging.every"},
        RangeCase{"averaging.every=0.0005", "averaging.every"},  // below the time step 0.001
        RangeCase{"averaging.every=0.001", ""}, RangeCase{"averaging.every=2", ""},
        RangeCase{"render.width=15", "render.width"},
        RangeCase{"render.height=8193", "render.height"}, RangeCase{"render.width=16", ""},
        RangeCase{"render.height=8192", ""}));

// ---------------------------------------------------------------------------------------------
// Hopper and walls

// averaging.every: absent means none; given, it is read as is and kept in the resolved scene.
TEST(SceneJson, AveragingEvery) {
  const LoadedScene none = parse_scene(hopper_scene(), "");
  EXPECT_EQ(none.scene.averaging.every, 0);
  EXPECT_FALSE(none.scene.averaging.wants_frames());
  EXPECT_FALSE(none.resolved["averaging"].contains("every"));
  const LoadedScene every = parse_scene(with(hopper_scene(), {"averaging.every=2.5"}), "");
  EXPECT_EQ(every.scene.averaging.every, 2.5);
  EXPECT_TRUE(every.scene.averaging.times.empty());
  EXPECT_TRUE(every.scene.averaging.wants_frames());
  EXPECT_EQ(every.resolved["averaging"]["every"], 2.5);
  // The resolved scene reads back to the same settings.
  EXPECT_EQ(parse_scene(every.resolved, "").scene.averaging, every.scene.averaging);
  expect_refused(with(hopper_scene(), {"time_step=0.01", "averaging.every=0.005"}),
                 "averaging.every", "time step");
}

TEST(SceneJson, HopperExpandsIntoACylinderThenABottom) {
  json j = with(hopper_scene(), {"hopper.height=30", "hopper.wall_friction=0.4"});
  j["walls"] = json::parse(R"([{"type": "plane", "point": [0, 0, 40], "normal": [0, 0, -2]}])");
  const LoadedScene l = parse_scene(j, "");
  const std::vector<WallDef>& w = l.scene.walls;
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[0].type, WallType::Cylinder);
  EXPECT_DOUBLE_EQ(w[0].radius, 5);
  EXPECT_DOUBLE_EQ(w[0].z_min, 0);
  EXPECT_DOUBLE_EQ(w[0].z_max, 30);
  EXPECT_DOUBLE_EQ(w[0].friction, 0.4);
  EXPECT_EQ(w[1].type, WallType::Bottom);
  EXPECT_DOUBLE_EQ(w[1].z, 0);
  EXPECT_DOUBLE_EQ(w[1].orifice_radius, 2);
  EXPECT_DOUBLE_EQ(w[1].friction, 0.4);
  EXPECT_EQ(w[2].type, WallType::Plane);
  EXPECT_EQ(w[2].normal, (Vec3Array{0, 0, -1}));  // normalised
  EXPECT_DOUBLE_EQ(w[2].point[2], 40);
  EXPECT_DOUBLE_EQ(w[2].friction, 0.5);  // the default
  // The resolved scene keeps the shorthand and lists only the explicit wall.
  EXPECT_EQ(l.resolved["walls"].size(), 1u);
  EXPECT_EQ(l.resolved["walls"][0]["normal"], json::parse("[0.0, 0.0, -1.0]"));
  EXPECT_DOUBLE_EQ(l.resolved["walls"][0]["friction"].get<double>(), 0.5);
}

TEST(SceneJson, NoHopperAndNoWallsIsOpenSpace) {
  const LoadedScene l = parse_scene(list_scene(), "");
  EXPECT_FALSE(l.scene.hopper.has_value());
  EXPECT_TRUE(l.scene.walls.empty());
  EXPECT_FALSE(l.scene.effects.walls);
  EXPECT_FALSE(l.resolved.contains("hopper"));
  EXPECT_DOUBLE_EQ(l.resolved["averaging"]["grid"]["r_max"].get<double>(), 10);
  EXPECT_DOUBLE_EQ(l.resolved["averaging"]["grid"]["z_max"].get<double>(), 10);
}

TEST(SceneJson, HopperNeedsADiameter) {
  json j = hopper_scene();
  j["hopper"].erase("diameter");
  expect_refused(j, "hopper.diameter", "required");
}

TEST(SceneJson, HopperHeightDefaultsToTheFillHeightPlusFive) {
  const json j = with(hopper_scene(), {"particles.fill.diameter_min=0.5"});
  const LoadedScene l = parse_scene(j, "");
  // N pi/6 E[d^3] / phi / (pi (D/2 - dmax/2)^2) + dmax, E[d^3] = (1 - 0.5^4) / (4 * 0.5).
  const double mean_d3 = (1 - std::pow(0.5, 4)) / (4 * 0.5);
  const double needed =
      100 * std::numbers::pi / 6 * mean_d3 / 0.3 / (std::numbers::pi * 4.5 * 4.5) + 1;
  EXPECT_NEAR(l.scene.hopper->height, needed + 5, 1e-12);
  EXPECT_DOUBLE_EQ(l.resolved["hopper"]["height"].get<double>(), l.scene.hopper->height);
  EXPECT_DOUBLE_EQ(l.scene.walls[0].z_max, l.scene.hopper->height);

  // Equal diameters: E[d^3] = d^3.
  const LoadedScene same = parse_scene(with(hopper_scene(), {"particles.fill.diameter_min=1"}), "");
  EXPECT_NEAR(same.scene.hopper->height, 100.0 / 6 / 0.3 / (4.5 * 4.5) + 1 + 5, 1e-12);
  // Given: kept.
  EXPECT_DOUBLE_EQ(parse_scene(with(hopper_scene(), {"hopper.height=12"}), "").scene.hopper->height,
                   12);
}

TEST(SceneJson, HopperHeightDefaultsToTheHighestListParticlePlusFive) {
  json j = list_scene();
  j["hopper"] = {{"diameter", 10}, {"orifice_diameter", 3}};
  const LoadedScene l = parse_scene(j, "");
  EXPECT_DOUBLE_EQ(l.scene.hopper->height, 8);
  EXPECT_DOUBLE_EQ(l.resolved["hopper"]["height"].get<double>(), 8);
}

TEST(SceneJson, WallsAreCheckedPerType) {
  const auto scene_with_wall = [](const std::string& wall) {
    json j = list_scene();
    j["walls"] = json::array({json::parse(wall)});
    return j;
  };
  const LoadedScene ok = parse_scene(
      scene_with_wall(R"({"type": "cylinder", "radius": 2, "z_min": -1, "z_max": 4})"), "");
  ASSERT_EQ(ok.scene.walls.size(), 1u);
  EXPECT_DOUBLE_EQ(ok.scene.walls[0].radius, 2);
  EXPECT_DOUBLE_EQ(ok.scene.walls[0].z_min, -1);
  EXPECT_DOUBLE_EQ(ok.scene.walls[0].friction, 0.5);
  const LoadedScene bottom =
      parse_scene(scene_with_wall(R"({"type": "bottom", "z": 1, "friction": 0.2})"), "");
  EXPECT_DOUBLE_EQ(bottom.scene.walls[0].orifice_radius, 0);
  EXPECT_DOUBLE_EQ(bottom.scene.walls[0].friction, 0.2);
  const LoadedScene plane =
      parse_scene(scene_with_wall(R"({"type": "plane", "normal": [3, 0, 4]})"), "");
  EXPECT_NEAR(plane.scene.walls[0].normal[0], 0.6, 1e-15);
  EXPECT_NEAR(plane.scene.walls[0].normal[2], 0.8, 1e-15);

  expect_refused(scene_with_wall(R"({"type": "plane", "normal": [0, 0, 0]})"), "walls.0.normal",
                 "zero vector");
  expect_refused(scene_with_wall(R"({"type": "cylinder", "radius": 0, "z_max": 4})"),
                 "walls.0.radius", "must be > 0");
  expect_refused(scene_with_wall(R"({"type": "cylinder", "radius": 1, "z_min": 4, "z_max": 4})"),
                 "walls.0.z_max", "must be > z_min (4), got 4");
  expect_refused(scene_with_wall(R"({"type": "cylinder", "radius": 1})"), "walls.0.z_max",
                 "required");
  expect_refused(scene_with_wall(R"({"type": "bottom", "orifice_radius": -1})"),
                 "walls.0.orifice_radius", "must be >= 0");
  expect_refused(scene_with_wall(R"({"type": "bottom", "friction": -1})"), "walls.0.friction",
                 "must be >= 0");
  expect_refused(scene_with_wall(R"({"type": "plane", "radius": 1})"), "walls.0.radius",
                 "unknown key");
  expect_refused(scene_with_wall(R"({"type": "cone"})"), "walls.0.type",
                 "must be one of plane, cylinder, bottom");
  expect_refused(scene_with_wall(R"({"radius": 1})"), "walls.0.type", "required");
  expect_refused(scene_with_wall(R"(3)"), "walls.0", "expected an object");
}

// ---------------------------------------------------------------------------------------------
// Particle sources

TEST(SceneJson, ParticlesNeedExactlyOneSource) {
  json none = hopper_scene();
  none["particles"] = json::object();
  expect_refused(none, "particles", "give exactly one of fill, list, file");
  json missing = hopper_scene();
  missing.erase("particles");
  expect_refused(missing, "particles", "give exactly one of fill, list, file");
  json two = hopper_scene();
  two["particles"]["list"] = list_scene()["particles"]["list"];
  expect_refused(two, "particles", "give exactly one of fill, list, file");
}

TEST(SceneJson, FillDiametersUpsideDownAreRefused) {
  expect_refused(
      with(hopper_scene(), {"particles.fill.diameter_min=1.2", "particles.fill.diameter_max=1"}),
      "particles.fill.diameter_min", "must be <= diameter_max (1), got 1.2");
  EXPECT_NO_THROW(parse_scene(
      with(hopper_scene(), {"particles.fill.diameter_min=1", "particles.fill.diameter_max=1"}),
      ""));
}

TEST(SceneJson, FillNeedsAHopper) {
  json j = hopper_scene();
  j.erase("hopper");
  expect_refused(j, "particles.fill", "hopper");
  expect_refused(with(hopper_scene(), {"particles.fill={}"}), "particles.fill.count", "required");
}

TEST(SceneJson, FillCountTheMachineCannotHoldIsRefused) {
  // 2^31 particles need 4 TiB at 2048 bytes each: refused for memory on any smaller machine.
  const double memory =
      static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  const SceneError e = error_of(with(hopper_scene(), {"particles.fill.count=2147483648"}));
  EXPECT_EQ(e.key_path, "particles.fill.count");
  EXPECT_NE(std::string(e.what()).find("at most"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("2147483648"), std::string::npos) << e.what();
  if (memory < 2147483648.0 * 2048) {
    EXPECT_NE(std::string(e.what()).find("GiB of memory"), std::string::npos) << e.what();
  }
  // Beyond 2^31 whatever the memory.
  for (const char* count : {"2147483649", "1000000000000", "1e30"}) {
    const SceneError big =
        error_of(with(hopper_scene(), {std::string("particles.fill.count=") + count}));
    EXPECT_EQ(big.key_path, "particles.fill.count");
    EXPECT_NE(std::string(big.what()).find("at most 2147483648 particles (2^31)"),
              std::string::npos)
        << big.what();
  }
  EXPECT_NO_THROW(parse_scene(with(hopper_scene(), {"particles.fill.count=100000"}), ""));
}

TEST(SceneJson, ListParticlesAreReadWithTheirDefaults) {
  const LoadedScene l = parse_scene(list_scene(), "");
  EXPECT_EQ(l.scene.particles.kind, SourceKind::List);
  ASSERT_EQ(l.scene.particles.list.size(), 2u);
  const ParticleInit& p = l.scene.particles.list[1];
  EXPECT_EQ(p.position, (Vec3Array{2, 0, 3}));
  EXPECT_DOUBLE_EQ(p.diameter, 0.8);
  EXPECT_EQ(p.velocity, (Vec3Array{1, 0, 0}));
  EXPECT_EQ(p.angular_velocity, (Vec3Array{0, 0, 0}));
  EXPECT_EQ(l.resolved["particles"]["list"][0]["velocity"], json::parse("[0.0, 0.0, 0.0]"));
}

TEST(SceneJson, ListParticlesAreChecked) {
  expect_refused(with(list_scene(), {"particles.list.1.diameter=0"}), "particles.list.1.diameter",
                 "must be > 0");
  json no_diameter = list_scene();
  no_diameter["particles"]["list"][0].erase("diameter");
  expect_refused(no_diameter, "particles.list.0.diameter", "required");
  expect_refused(with(list_scene(), {"particles.list=[]"}), "particles.list", "at least one");
  expect_refused(with(list_scene(), {"particles.list.0.spin=[0,0,0]"}), "particles.list.0.spin",
                 "unknown key");
  expect_refused(with(list_scene(), {"particles.snapshot=last"}), "particles.snapshot",
                 "particles.file");
}

TEST(SceneJson, CoincidentCentresNameBothParticles) {
  json j = list_scene();
  json list = json::array();
  for (int i = 0; i < 10; ++i) list.push_back({{"position", {i * 1.5, 0, 1}}, {"diameter", 1}});
  list[7]["position"] = list[3]["position"];
  j["particles"]["list"] = list;
  expect_refused(j, "particles.list", "particles 3 and 7 have the same centre");

  list[7]["position"] = {3 * 1.5 + 1e-10, 1e-10, 1};  // closer than 1e-9: the same centre
  j["particles"]["list"] = list;
  expect_refused(j, "particles.list", "particles 3 and 7 have the same centre");

  list[7]["position"] = {3 * 1.5 + 1e-6, 0, 1};  // merely overlapping: accepted
  j["particles"]["list"] = list;
  EXPECT_NO_THROW(parse_scene(j, ""));
}

TEST(SceneJson, CoincidentCentreCheckScalesToLargeFlatLists) {
  // 40000 particles in the plane x = 0: quadratic in a sort-by-x sweep, linear in a grid.
  json j = list_scene();
  json list = json::array();
  for (int a = 0; a < 200; ++a) {
    for (int b = 0; b < 200; ++b) {
      list.push_back({{"position", {0, a * 1.0, b * 1.0}}, {"diameter", 1}});
    }
  }
  j["particles"]["list"] = list;
  EXPECT_EQ(parse_scene(j, "").scene.particles.list.size(), 40000u);
  j["particles"]["list"][39999]["position"] = {0, 0, 0};
  expect_refused(j, "particles.list", "particles 0 and 39999 have the same centre");
}

TEST_F(SceneFiles, TextParticleFileWithHeaderCommentsAndCommas) {
  const std::string path = write("packing.csv",
                                 "# a packing\n"
                                 "x, y, z, diameter\n"
                                 "\n"
                                 "0, 0, 1, 1   # first\n"
                                 "2.5\t0 1 0.9\r\n"
                                 "+1e0,2,3,0.8\n");
  const std::vector<ParticleInit> p = read_particle_text_file(path);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].position, (Vec3Array{0, 0, 1}));
  EXPECT_DOUBLE_EQ(p[1].position[0], 2.5);
  EXPECT_DOUBLE_EQ(p[1].diameter, 0.9);
  EXPECT_EQ(p[2].position, (Vec3Array{1, 2, 3}));
  EXPECT_EQ(read_particle_text_file(write("plain.txt", "0 0 1 1\n")).size(), 1u);
}

TEST_F(SceneFiles, TextParticleFileErrorsNameFileAndLine) {
  const auto message = [](const std::string& path) {
    try {
      read_particle_text_file(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("<accepted>");
  };
  const std::string two_headers = write("a.txt", "x y z d\n0 0 1 1\n1 1 one 1\n");
  EXPECT_EQ(message(two_headers).rfind(two_headers + ":3: column 3 \"one\" is not a number", 0), 0u)
      << message(two_headers);
  const std::string five = write("b.txt", "0 0 1 1 7\n");
  EXPECT_EQ(message(five).rfind(five + ":1: expected 4 columns", 0), 0u) << message(five);
  const std::string bad_d = write("c.txt", "# c\n0 0 1 -1\n");
  EXPECT_EQ(message(bad_d).rfind(bad_d + ":2: diameter must be > 0", 0), 0u) << message(bad_d);
  const std::string empty = write("d.txt", "x y z d\n# nothing\n");
  EXPECT_NE(message(empty).find("no particles"), std::string::npos);
  EXPECT_NE(message((dir_ / "missing.txt").string()).find("missing.txt: cannot open"),
            std::string::npos);
}

TEST_F(SceneFiles, FileSourceIsReadRelativeToBaseDir) {
  write("p.txt", "x y z d\n0 0 1 1\n0 0 4 1\n");
  json j = list_scene();
  j["particles"] = {{"file", "p.txt"}};
  j["hopper"] = {{"diameter", 10}};
  const LoadedScene l = parse_scene(j, dir_.string());
  EXPECT_EQ(l.scene.particles.kind, SourceKind::File);
  ASSERT_EQ(l.scene.particles.list.size(), 2u);
  EXPECT_EQ(fs::path(l.scene.particles.file), fs::absolute(dir_ / "p.txt").lexically_normal());
  EXPECT_EQ(l.resolved["particles"]["file"], l.scene.particles.file);
  EXPECT_FALSE(l.resolved["particles"].contains("snapshot"));
  EXPECT_DOUBLE_EQ(l.scene.hopper->height, 9);  // highest centre + 5

  const SceneError e = error_of(j, "/nonexistent-dir");
  EXPECT_EQ(e.key_path, "particles.file");
  EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos) << e.what();
  j["particles"]["snapshot"] = "last";
  expect_refused(j, "particles.snapshot", "only applies to an .h5");
}

TEST_F(SceneFiles, FileSourceErrorsNameTheFileLine) {
  const std::string path = write("p.txt", "0 0 1 1\n0 0 x 1\n");
  json j = list_scene();
  j["particles"] = {{"file", path}};
  const SceneError e = error_of(j);
  EXPECT_EQ(e.key_path, "particles.file");
  EXPECT_NE(std::string(e.what()).find(path + ":2:"), std::string::npos) << e.what();
}

TEST_F(SceneFiles, FileSourceCoincidentCentresAreRefused) {
  json j = list_scene();
  j["particles"] = {{"file", write("p.txt", "0 0 1 1\n5 0 1 1\n0 0 1 0.5\n")}};
  expect_refused(j, "particles.file", "particles 0 and 2 have the same centre");
}

TEST_F(SceneFiles, H5FileSourceGoesThroughTheSnapshotReader) {
  json j = list_scene();
  j["particles"] = {{"file", "missing.h5"}, {"snapshot", "first"}};
  const SceneError e = error_of(j, dir_.string());
  EXPECT_EQ(e.key_path, "particles.file");
  EXPECT_NE(std::string(e.what()).find("missing.h5"), std::string::npos) << e.what();
}

TEST_F(SceneFiles, H5FileSourceReadsTheChosenSnapshot) {
  const std::string path = (dir_ / "settled.h5").string();
  SnapshotWriter writer(path);
  for (int k = 0; k < 2; ++k) {
    Snapshot s;
    s.time = k;
    s.id = {0, 1};
    s.radius = {0.5, 0.4};
    s.position = {Eigen::Vector3d(0, 0, 1 + k), Eigen::Vector3d(2, 0, 1)};
    s.velocity = {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, 0, 0)};
    s.angular_velocity = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 3, 0)};
    writer.append(s);
  }
  json j = list_scene();
  j["particles"] = {{"file", "settled.h5"}};
  const LoadedScene last = parse_scene(j, dir_.string());
  EXPECT_EQ(last.scene.particles.kind, SourceKind::File);
  EXPECT_EQ(last.scene.particles.snapshot, "last");
  EXPECT_EQ(last.resolved["particles"]["snapshot"], "last");
  ASSERT_EQ(last.scene.particles.list.size(), 2u);
  EXPECT_DOUBLE_EQ(last.scene.particles.list[0].position[2], 2);
  EXPECT_DOUBLE_EQ(last.scene.particles.list[1].diameter, 0.8);
  EXPECT_DOUBLE_EQ(last.scene.particles.list[1].angular_velocity[1], 3);
  expect_round_trip(j, dir_.string());

  j["particles"]["snapshot"] = "first";
  EXPECT_DOUBLE_EQ(parse_scene(j, dir_.string()).scene.particles.list[0].position[2], 1);
  j["particles"]["snapshot"] = 3;
  expect_refused(j, "particles.snapshot", "expected a string");
}

// ---------------------------------------------------------------------------------------------
// Stages

TEST(SceneJson, StagesNeedADurationOrAnEndCondition) {
  const LoadedScene l = parse_scene(
      with(hopper_scene(), {R"(stages=[{"name": "settle", "until": {"kinetic_energy_below": 1e-5},
                        "max_duration": 100}, {"open_orifice": true, "duration": 30}])"}),
      "");
  ASSERT_EQ(l.scene.stages.size(), 2u);
  EXPECT_EQ(l.scene.stages[0].name, "settle");
  EXPECT_DOUBLE_EQ(*l.scene.stages[0].kinetic_energy_below, 1e-5);
  EXPECT_DOUBLE_EQ(*l.scene.stages[0].max_duration, 100);
  EXPECT_FALSE(l.scene.stages[0].duration.has_value());
  EXPECT_EQ(l.scene.stages[1].name, "stage1");
  EXPECT_TRUE(l.scene.stages[1].open_orifice);
  EXPECT_DOUBLE_EQ(*l.scene.stages[1].duration, 30);

  expect_refused(with(hopper_scene(), {R"(stages=[{"open_orifice": true}])"}), "stages.0",
                 "give duration");
  expect_refused(with(hopper_scene(), {R"(stages.0={"until": {"kinetic_energy_below": 1}})"}),
                 "stages.0.max_duration", "required with until");
  expect_refused(with(hopper_scene(),
                      {R"(stages.0.until={"kinetic_energy_below": 0})", "stages.0.max_duration=3"}),
                 "stages.0.until.kinetic_energy_below", "must be > 0");
  expect_refused(with(hopper_scene(), {R"(stages.0.until={})", "stages.0.max_duration=3"}),
                 "stages.0.until.kinetic_energy_below", "required");
  expect_refused(with(hopper_scene(), {R"(stages.0={"until": {"kinetic_energy_below": 1},
                                                    "max_duration": 0})"}),
                 "stages.0.max_duration", "must be > 0");
  expect_refused(with(hopper_scene(), {"stages=[]"}), "stages", "non-empty");
  json no_stages = hopper_scene();
  no_stages.erase("stages");
  expect_refused(no_stages, "stages", "required");
}

// ---------------------------------------------------------------------------------------------
// Averaging and render

TEST(SceneJson, AveragingChoicesAreChecked) {
  const LoadedScene l = parse_scene(
      with(hopper_scene(), {"averaging.kernel=lucy", R"(averaging.fields=["density", "stress"])",
                            "averaging.symmetric_two_point=true", "averaging.grid.z_min=-2"}),
      "");
  EXPECT_EQ(l.resolved["averaging"]["kernel"], "lucy");
  EXPECT_EQ(l.resolved["averaging"]["fields"], json::parse(R"(["density", "stress"])"));
  EXPECT_EQ(l.resolved["averaging"]["symmetric_two_point"], true);
  EXPECT_DOUBLE_EQ(l.resolved["averaging"]["grid"]["z_min"].get<double>(), -2);
  expect_refused(with(hopper_scene(), {"averaging.kernel=box"}), "averaging.kernel",
                 "must be one of sb, gaussian, lucy, heaviside");
  expect_refused(with(hopper_scene(), {R"(averaging.fields=["density", "pressure"])"}),
                 "averaging.fields.1", "must be one of");
  expect_refused(with(hopper_scene(), {R"(averaging.fields=["stress", "stress"])"}),
                 "averaging.fields.1", "listed twice");
  expect_refused(with(hopper_scene(), {"averaging.azimuthal_samples=2.5"}),
                 "averaging.azimuthal_samples", "integer");
}

TEST(SceneJson, RenderChoicesAreChecked) {
  const LoadedScene l = parse_scene(
      with(hopper_scene(), {R"(render.images=["particles", "stress_rz"])", "render.times=[0, 5]",
                            "render.width=640", "render.color_by=id"}),
      "");
  EXPECT_EQ(l.resolved["render"]["images"], json::parse(R"(["particles", "stress_rz"])"));
  EXPECT_EQ(l.resolved["render"]["width"], 640);
  EXPECT_EQ(l.resolved["render"]["color_by"], "id");
  expect_refused(with(hopper_scene(), {R"(render.images=["contour"])"}), "render.images.0",
                 "must be one of particles");
  expect_refused(with(hopper_scene(), {"render.width=640.5"}), "render.width", "integer");
  expect_refused(with(hopper_scene(), {"render.color_by=3"}), "render.color_by",
                 "expected a string");
}

// ---------------------------------------------------------------------------------------------
// Effects

TEST(SceneJson, EffectsFollowTheParameters) {
  const EffectsDef on = parse_scene(hopper_scene(), "").scene.effects;
  EXPECT_TRUE(on.friction && on.normal_damping && on.tangential_damping && on.rolling_friction &&
              on.gravity && on.walls);

  EXPECT_FALSE(parse_scene(with(hopper_scene(), {"material.rolling_friction=0"}), "")
                   .scene.effects.rolling_friction);
  EXPECT_FALSE(parse_scene(with(hopper_scene(), {"material.normal_damping=0"}), "")
                   .scene.effects.normal_damping);
  EXPECT_FALSE(parse_scene(with(hopper_scene(), {"gravity=[0, 0, 0]"}), "").scene.effects.gravity);
  // Particle friction 0 but wall friction > 0: friction stays on.
  EXPECT_TRUE(
      parse_scene(with(hopper_scene(), {"material.friction=0"}), "").scene.effects.friction);
  // No friction anywhere: friction off, and tangential damping with it.
  const LoadedScene frictionless =
      parse_scene(with(hopper_scene(), {"material.friction=0", "hopper.wall_friction=0"}), "");
  EXPECT_FALSE(frictionless.scene.effects.friction);
  EXPECT_FALSE(frictionless.scene.effects.tangential_damping);
  EXPECT_EQ(frictionless.resolved["effects"]["friction"], false);
  EXPECT_EQ(frictionless.resolved["effects"]["tangential_damping"], false);
}

TEST(SceneJson, EffectOverridesCanOnlyTurnEffectsOff) {
  const LoadedScene off = parse_scene(
      with(hopper_scene(), {"effects.rolling_friction=false", "effects.walls=false"}), "");
  EXPECT_FALSE(off.scene.effects.rolling_friction);
  EXPECT_FALSE(off.scene.effects.walls);
  EXPECT_TRUE(off.scene.effects.friction);
  EXPECT_EQ(off.resolved["effects"],
            json::parse(R"({"friction": true, "normal_damping": true, "tangential_damping": true,
                            "rolling_friction": false, "gravity": true, "walls": false})"));
  // Friction switched off takes tangential damping with it.
  EXPECT_FALSE(parse_scene(with(hopper_scene(), {"effects.friction=false"}), "")
                   .scene.effects.tangential_damping);
  // true for an effect the parameters make vanish: still off.
  const LoadedScene vanished = parse_scene(
      with(hopper_scene(), {"material.rolling_friction=0", "effects.rolling_friction=true"}), "");
  EXPECT_FALSE(vanished.scene.effects.rolling_friction);
  EXPECT_EQ(vanished.resolved["effects"]["rolling_friction"], false);
  expect_refused(with(hopper_scene(), {"effects.gravity=0"}), "effects.gravity",
                 "expected true or false");
}

// ---------------------------------------------------------------------------------------------
// --set

TEST(ApplySet, ValuesAreJsonOrElseStrings) {
  json j = hopper_scene();
  apply_set(j, "time_step=0.0005");
  apply_set(j, "hopper.diameter=12");
  apply_set(j, "name=\"quoted\"");
  apply_set(j, "preset=bare words");
  apply_set(j, "gravity=[0, 0, -2]");
  apply_set(j, "output.contacts=true");
  apply_set(j, "render.color_by=NaN");  // not JSON: the string "NaN"
  EXPECT_EQ(j["time_step"], 0.0005);
  EXPECT_EQ(j["hopper"]["diameter"], 12);
  EXPECT_EQ(j["name"], "quoted");
  EXPECT_EQ(j["preset"], "bare words");
  EXPECT_EQ(j["gravity"], json::parse("[0, 0, -2]"));
  EXPECT_EQ(j["output"]["contacts"], true);
  EXPECT_EQ(j["render"]["color_by"], "NaN");
  // "NaN" for a number is thus a type error, not a silent NaN.
  expect_refused(with(hopper_scene(), {"time_step=NaN"}), "time_step",
                 "expected a number, got string \"NaN\"");
}

// Found by fuzz/fuzz_scene: a value that is not UTF-8 became a string that no message (and no
// scene.json) could be written with (nlohmann::json::dump threw type_error 316).
TEST(ApplySet, TextThatIsNotUtf8IsRefused) {
  json j = hopper_scene();
  try {
    apply_set(j, "stages.1.duration=\xf5\xff\xfe");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("UTF-8"), std::string::npos) << e.what();
  }
  EXPECT_EQ(j, hopper_scene()) << "nothing changed";
  // A refused value of another type is shown with the bytes replaced, not thrown on.
  json k = hopper_scene();
  k["time_step"] = std::string("\xf5x");
  expect_refused(k, "time_step", "expected a number");
}

// Found by fuzz/fuzz_scene: a number beyond a double escaped as json::out_of_range.
TEST(ApplySet, ANumberBeyondADoubleIsRefused) {
  json j = hopper_scene();
  try {
    apply_set(j, "time_step=22e5222223");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("beyond the range of a double"), std::string::npos) << e.what();
  }
}

TEST(ApplySet, NumericStepsIndexArrays) {
  json j = with(hopper_scene(), {R"(stages=[{"duration": 1}, {"duration": 2}])"});
  apply_set(j, "stages.1.duration=30");
  EXPECT_EQ(j["stages"][1]["duration"], 30);
  EXPECT_EQ(j["stages"][0]["duration"], 1);
  apply_set(j, "gravity=[0, 0, -1]");
  apply_set(j, "gravity.2=-9.81");
  EXPECT_EQ(j["gravity"][2], -9.81);
}

TEST(ApplySet, IndexOutOfRangeNamesThePath) {
  json j = hopper_scene();
  const json before = j;
  try {
    apply_set(j, "stages.3.duration=30");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.key_path, "stages.3");
    EXPECT_NE(std::string(e.what()).find("out of range: stages has 1 entry, index 0"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(j, before);
  EXPECT_THROW(apply_set(j, "stages.x.duration=30"), SceneError);
}

TEST(ApplySet, MissingObjectsAreCreated) {
  json j = hopper_scene();
  apply_set(j, "averaging.grid.spacing=0.25");
  apply_set(j, "material.friction=0.4");
  EXPECT_EQ(j["averaging"]["grid"]["spacing"], 0.25);
  EXPECT_EQ(j["material"]["friction"], 0.4);
  EXPECT_DOUBLE_EQ(parse_scene(j, "").resolved["averaging"]["grid"]["spacing"].get<double>(), 0.25);
  json empty;
  apply_set(empty, "a.b.c=1");
  EXPECT_EQ(empty, json::parse(R"({"a": {"b": {"c": 1}}})"));
}

TEST(ApplySet, BadAssignmentsAreRefusedAndLeaveTheSceneAlone) {
  json j = hopper_scene();
  const json before = j;
  const auto key_path_of = [&j](const std::string& assignment) {
    try {
      apply_set(j, assignment);
    } catch (const SceneError& e) {
      return e.key_path;
    }
    return std::string("<accepted>");
  };
  EXPECT_EQ(key_path_of("time_step"), "time_step");                    // no '='
  EXPECT_EQ(key_path_of("hopper..diameter=3"), "hopper..diameter");    // empty step
  EXPECT_EQ(key_path_of("walls.0.radius=3"), "walls.0");               // no array to index
  EXPECT_EQ(key_path_of("hopper.diameter.x=3"), "hopper.diameter.x");  // through a number
  EXPECT_EQ(j, before);
}

// ---------------------------------------------------------------------------------------------
// Scene files

TEST_F(SceneFiles, LoadAppliesSetsInOrderAndResolvesFilesNextToTheScene) {
  write("p.txt", "0 0 1 1\n3 0 1 1\n");
  const std::string path = write("scene.json", R"({
    "name": "from file",
    "particles": {"file": "p.txt"},
    "stages": [{"duration": 1}, {"duration": 2}]
  })");
  const LoadedScene l = load_scene_file(
      path, {"time_step=0.002", "time_step=0.0005", "stages.1.duration=30", "seed=7"});
  EXPECT_EQ(l.scene.name, "from file");
  EXPECT_DOUBLE_EQ(l.scene.time_step, 0.0005);
  EXPECT_DOUBLE_EQ(*l.scene.stages[1].duration, 30);
  EXPECT_EQ(l.scene.seed, 7u);
  EXPECT_EQ(l.scene.particles.list.size(), 2u);
}

TEST_F(SceneFiles, LoadNamesTheFileOnSyntaxErrors) {
  const std::string path = write("bad.json", "{\n  \"name\": \"x\",\n  \"seed\": ,\n}\n");
  try {
    load_scene_file(path, {});
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(path + ": invalid JSON: parse error at line 3, column", 0), 0u) << m;
    EXPECT_EQ(e.key_path, "");
  }
  try {
    load_scene_file((dir_ / "none.json").string(), {});
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("none.json: cannot open scene file"), std::string::npos)
        << e.what();
  }
}

TEST_F(SceneFiles, LoadReportsBadSetsAndBadScenes) {
  const std::string path = write("scene.json", hopper_scene().dump());
  EXPECT_THROW(load_scene_file(path, {"stages.5.duration=1"}), SceneError);
  try {
    load_scene_file(path, {"material.poisson_ratio=0.7"});
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_STREQ(e.what(), "material.poisson_ratio: must be in (-1, 0.5), got 0.7");
  }
}

}  // namespace
}  // namespace hopper
