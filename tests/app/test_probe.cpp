// `hopper probe RUN_DIR --r R --z Z` (run/probe.hpp, io/probe_json.hpp): the JSON of SPEC.md for
// a run made by `hopper run` with averaging.every, its values those of the stored frames at the
// nearest grid point, and every bad input refused with the parameter named.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "tests/support/process.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// 150 spheres in a hopper of diameter 6, discharged for 1.5: frames every 0.5 of density,
// velocity and stress on a grid of spacing 1 (r 0..3, z 0..6).
json probe_scene() {
  return json::parse(R"({
    "name": "probed",
    "seed": 5,
    "hopper": {"diameter": 6, "orifice_diameter": 3, "height": 20},
    "particles": {"fill": {"count": 150, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 0.5},
               {"name": "discharge", "open_orifice": true, "duration": 1.5}],
    "output": {"snapshot_interval": 0, "contacts": false},
    "averaging": {"spatial_width": 1, "temporal_width": 0, "every": 0.5,
                  "grid": {"r_max": 3, "z_min": 0, "z_max": 6, "spacing": 1},
                  "azimuthal_samples": 4, "fields": ["density", "velocity", "stress"]}
  })");
}

class Probe : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    temp_ = new test::TempDir("hopper_probe");
    run_dir_ = temp_->path() / "run";
    const fs::path scene = temp_->path() / "scene.json";
    std::ofstream(scene) << probe_scene().dump();
    const test::Process p = test::run_hopper(
        {"run", scene.string(), "--out", run_dir_.string(), "--threads", "1"}, temp_->path());
    ASSERT_EQ(p.exit_code, 0) << p.err;
  }
  static void TearDownTestSuite() {
    delete temp_;
    temp_ = nullptr;
  }
  test::Process probe(std::vector<std::string> args) {
    args.insert(args.begin(), "probe");
    return test::run_hopper(args, here_.path());
  }
  static test::TempDir* temp_;
  static fs::path run_dir_;
  const test::TempDir here_{"hopper_probe_case", test::TempDir::IfTestFailed};
};
test::TempDir* Probe::temp_ = nullptr;
fs::path Probe::run_dir_;

TEST_F(Probe, TheNearestGridPointOfEveryFrame) {
  const test::Process p = probe({run_dir_.string(), "--r", "1.2", "--z", "2.45"});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const json j = json::parse(p.out);
  EXPECT_EQ(j["r"], 1.2);
  EXPECT_EQ(j["z"], 2.45);
  EXPECT_EQ(j["grid_r"], 1.0);
  EXPECT_EQ(j["grid_z"], 2.0);
  EXPECT_EQ(j["grid_index"], json({{"r", 1}, {"z", 2}}));
  EXPECT_EQ(j["components"]["vector"], json({"r", "theta", "z"}));
  EXPECT_EQ(j["components"]["tensor"][2][2], "zz");

  const std::string path = (run_dir_ / "fields.h5").string();
  const std::vector<FieldFrameInfo> stored = list_field_frames(path);
  ASSERT_EQ(stored.size(), 4u);  // 0, 0.5, 1, 1.5
  ASSERT_EQ(j["frames"].size(), stored.size());
  const std::size_t nr = 4, at = 2 * nr + 1;
  for (std::size_t f = 0; f < stored.size(); ++f) {
    const json& fr = j["frames"][f];
    const StoredFieldFrame whole = read_field_frame(path, stored[f].key);
    EXPECT_EQ(fr["discharge_time"], stored[f].discharge_time);
    EXPECT_EQ(fr["time"], stored[f].time);
    EXPECT_EQ(fr["density"], whole.frame.density[at]);
    ASSERT_EQ(fr["velocity"].size(), 3u);
    EXPECT_EQ(fr["velocity"][2], whole.frame.velocity[at * 3 + 2]);  // u_z
    ASSERT_EQ(fr["stress"].size(), 3u);
    EXPECT_EQ(fr["stress"][2][2], whole.frame.stress[at * 9 + 8]);  // T_zz
    EXPECT_EQ(fr["stress"][0][2], whole.frame.stress[at * 9 + 2]);  // T_rz
    EXPECT_EQ(fr["stress_contact"][1][1], whole.frame.stress_contact[at * 9 + 4]);
    EXPECT_FALSE(fr.contains("couple_stress"));  // not in averaging.fields
  }
  // Somewhere in the bed there is material.
  const test::Process low = probe({run_dir_.string(), "--r", "0", "--z", "1"});
  ASSERT_EQ(low.exit_code, 0) << low.err;
  EXPECT_GT(json::parse(low.out)["frames"][0]["density"].get<double>(), 0.1);
}

TEST_F(Probe, BadInputNamesTheParameter) {
  test::Process p = probe({run_dir_.string(), "--r", "abc", "--z", "1"});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("r: must be a number"), std::string::npos) << p.err;
  p = probe({run_dir_.string(), "--r", "1", "--z", "6.6"});  // the grid ends at 6 (+0.5)
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("z: must be on the fields grid"), std::string::npos) << p.err;
  p = probe({run_dir_.string(), "--r", "-0.7", "--z", "1"});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("r: "), std::string::npos) << p.err;
  p = probe({run_dir_.string(), "--r", "3.4", "--z", "-0.4"});  // within half a spacing
  EXPECT_EQ(p.exit_code, 0) << p.err;
  EXPECT_EQ(json::parse(p.out)["grid_r"], 3.0);
  p = probe({run_dir_.string(), "--r", "1"});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("--z"), std::string::npos) << p.err;

  const fs::path bare = here_.path() / "bare";
  fs::create_directories(bare);
  p = probe({bare.string(), "--r", "1", "--z", "1"});
  EXPECT_EQ(p.exit_code, 1);
  EXPECT_NE(p.err.find("no fields.h5"), std::string::npos) << p.err;
  p = probe({(here_.path() / "nowhere").string(), "--r", "1", "--z", "1"});
  EXPECT_EQ(p.exit_code, 1);
  EXPECT_NE(p.err.find("not a run directory"), std::string::npos) << p.err;
}

}  // namespace
}  // namespace hopper
