// The command line (issue 16): `hopper validate` prints the cost estimate (a summary on stderr,
// the JSON under "estimate", and with --json the estimate alone), and `hopper run` ends within
// about a second of SIGINT or SIGTERM even in the middle of an averaging frame of hours, exit 1
// (stopped), its files readable.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/process.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/timing.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using clock_type = std::chrono::steady_clock;

TEST(ValidateEstimate, PrintsTheEstimate) {
  test::TempDir dir("hopper_validate_estimate");
  const std::string small = std::string(HOPPER_SOURCE_DIR) + "/scenes/hopper-small.json";
  const test::Process p = test::run_hopper({"validate", small}, dir.path());
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const json out = json::parse(p.out);
  ASSERT_TRUE(out.contains("estimate"));
  EXPECT_GT(out["estimate"]["wall_seconds"].get<double>(), 0);
  EXPECT_NE(p.err.find("cost estimate"), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("a stop takes effect within"), std::string::npos) << p.err;

  const test::Process j = test::run_hopper(
      {"validate", small, "--json", "--set", "averaging.azimuthal_samples=100000000"}, dir.path());
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const json e = json::parse(j.out);
  EXPECT_EQ(e["work_key"], "averaging.azimuthal_samples");
  EXPECT_GT(e["bound"]["seconds"]["averaging"].get<double>(), 86400.0);
  EXPECT_NE(j.err.find("days"), std::string::npos) << j.err;
}

json frame_of_hours() {
  return json::parse(R"({
    "name": "hours",
    "hopper": {"diameter": 6, "orifice_diameter": 2.5, "height": 20},
    "particles": {"fill": {"count": 300, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 0.2},
               {"name": "discharge", "open_orifice": true, "duration": 10000}],
    "output": {"snapshot_interval": 0.05, "contacts": true},
    "averaging": {"spatial_width": 1, "temporal_width": 0, "times": [0.05],
                  "azimuthal_samples": 1000000, "fields": ["density", "velocity", "stress"]}
  })");
}

void stop_with(int sig) {
  test::TempDir dir("hopper_run_signal");
  const fs::path scene = dir.path() / "scene.json";
  std::ofstream(scene) << frame_of_hours().dump();
  const fs::path out = dir.path() / "run";
  const pid_t pid = test::spawn_hopper(
      {"run", scene.string(), "--out", out.string(), "--threads", "2"}, dir.path());
  ASSERT_GT(pid, 0);
  // In the frame: the sample taken and out of the averaging queue.
  const auto deadline = clock_type::now() + std::chrono::seconds(30);
  bool in_frame = false;
  while (clock_type::now() < deadline && !in_frame) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    try {
      const RunStatus st = read_status(out.string());
      in_frame = st.extra.contains("averaging") &&
                 st.extra["averaging"].value("samples", 0) >= 1 &&
                 st.extra["averaging"].value("queued", 1) == 0;
    } catch (const std::exception&) {
    }
  }
  ASSERT_TRUE(in_frame);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto t0 = clock_type::now();
  ::kill(pid, sig);
  const test::Process p = test::wait_for(pid, dir.path());
  const double took = std::chrono::duration<double>(clock_type::now() - t0).count();
  std::printf("[ measured ] hopper run ended %.3f s after %s, in an averaging frame\n", took,
              sig == SIGINT ? "SIGINT" : "SIGTERM");
  EXPECT_EQ(p.exit_code, 1) << p.err;
  EXPECT_LT(took, test::kStopWithin);
  EXPECT_EQ(read_status(out.string()).state, RunState::Stopped);
  // What it wrote reads back: the snapshots, the empty fields file, the series.
  EXPECT_FALSE(list_snapshots((out / "snapshots.h5").string()).empty());
  EXPECT_TRUE(list_field_frames((out / "fields.h5").string()).empty());
  EXPECT_FALSE(read_series((out / "series.csv").string()).empty());
  EXPECT_TRUE(fs::exists(out / "checkpoint.h5"));
}

TEST(RunSignal, SigintInAnAveragingFrame) { stop_with(SIGINT); }
TEST(RunSignal, SigtermInAnAveragingFrame) { stop_with(SIGTERM); }

}  // namespace
}  // namespace hopper
