// The cost estimate (run/estimate.hpp): what the scenes cost and which key drives it,
// the bound above the expected, the estimate of a hostile scene made without allocating by its
// sizes, and a small run's counts and bytes against the estimate's.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>

#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "run/disk_budget.hpp"
#include "run/estimate.hpp"
#include "run/run.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

Scene preset(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scene_file(std::string(HOPPER_SOURCE_DIR) + "/scenes/" + name + ".json", sets)
      .scene;
}

TEST(Estimate, PresetsAreFiniteAndTheBoundIsAbove) {
  for (const char* name : {"hopper-small", "hopper-paper"}) {
    const CostEstimate e = estimate_cost(preset(name));
    SCOPED_TRACE(name);
    EXPECT_GT(e.expected.particle_steps, 0);
    EXPECT_GE(e.bound.particle_steps, e.expected.particle_steps);
    EXPECT_GE(e.bound.total_s, e.expected.total_s);
    EXPECT_GE(e.bound.output_bytes, e.expected.output_bytes);
    EXPECT_GT(e.expected.frames, 0);
    EXPECT_GT(e.expected.images, 0);
    EXPECT_GT(e.expected.contact_bytes, 0);
    EXPECT_GT(e.bound.peak_memory_bytes, 50e6);
    EXPECT_LT(e.bound.peak_memory_bytes, 4e9);
    EXPECT_TRUE(std::isfinite(e.bound.total_s));
    // Both presets' stops take effect well within a second.
    EXPECT_LT(e.stop_latency_s, 1.0) << e.stop_latency_what;
    const json j = to_json(e);
    EXPECT_EQ(j["bound"]["seconds"]["total"], e.bound.total_s);
    EXPECT_FALSE(describe(e).empty());
  }
  // The paper's hopper costs more than the small one by about its particles.
  const CostEstimate small = estimate_cost(preset("hopper-small"));
  const CostEstimate paper = estimate_cost(preset("hopper-paper"));
  EXPECT_GT(paper.bound.particle_steps, 5 * small.bound.particle_steps);
}

// The first scene: days of averaging, named by its key.
TEST(Estimate, AzimuthsDominate) {
  const auto t0 = std::chrono::steady_clock::now();
  const CostEstimate e =
      estimate_cost(preset("hopper-small", {"averaging.azimuthal_samples=100000000"}));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(took, 0.5) << "the estimate must not do the work";
  EXPECT_EQ(e.work_part, "averaging");
  EXPECT_EQ(e.work_key, "averaging.azimuthal_samples");
  EXPECT_GT(e.bound.averaging_s, 86400.0) << "a frame of 10^8 azimuths takes days";
  EXPECT_EQ(e.azimuths, 1e8);
}

// The second scene: a snapshot every step of 462 time units.
TEST(Estimate, SnapshotsEveryStepDominateTheBytes) {
  const CostEstimate e = estimate_cost(preset("hopper-small", {"output.snapshot_interval=0.001"}));
  EXPECT_EQ(e.output_part, "contacts");  // the preset stores contacts with every snapshot
  EXPECT_EQ(e.output_key, "output.snapshot_interval");
  EXPECT_GT(e.bound.output_bytes, 1e11);
  EXPECT_GT(e.bound.snapshots, 462000 - 10);
  const CostEstimate no_contacts = estimate_cost(preset(
      "hopper-small", {"output.snapshot_interval=0.001", "output.contacts=false"}));
  EXPECT_EQ(no_contacts.output_key, "output.snapshot_interval");
}

TEST(Estimate, HostileSizesCostTheEstimateNothing) {
  const auto t0 = std::chrono::steady_clock::now();
  const CostEstimate e = estimate_cost(preset(
      "hopper-small", {"averaging.azimuthal_samples=1000000000", "averaging.every=0.001",
                       "averaging.grid.spacing=0.001", "render.times=[0,1,2,3,4,5,6,7,8,9]",
                       "render.width=8192", "render.height=8192"}));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(took, 1.0);
  EXPECT_GT(e.bound.total_s, 1e9);
  EXPECT_GT(e.bound.frames, 1e5);
  EXPECT_GT(e.stop_latency_s, 0.5) << "an 8192 x 8192 image is not drawn in an instant";
}

// A small run against its estimate: the counts exactly (snapshots, frames, images, VTUs), the
// particle-steps of the bound (durations only: nobody leaves before the orifice opens) and the
// bytes within a factor of 2.
TEST(Estimate, ASmallRunAgainstItsEstimate) {
  test::TempDir dir("hopper_estimate_run");
  const json scene = {
      {"name", "estimated"},
      {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 2.0}, {"height", 20.0}}},
      {"particles", {{"fill", {{"count", 200}, {"initial_speed", 0.5}}}}},
      {"stages",
       {{{"name", "fill"}, {"duration", 1.0}}, {{"name", "settle"}, {"duration", 1.0}}}},
      {"output", {{"snapshot_interval", 0.25}, {"contacts", true}}},
      {"averaging",
       {{"spatial_width", 1.0}, {"temporal_width", 0.0}, {"times", {0.5, 1.5}},
        {"fields", {"density", "velocity", "stress"}}}},
      {"render",
       {{"times", {1.0}}, {"images", {"particles", "density"}}, {"width", 128},
        {"height", 96}}}};
  const LoadedScene loaded = parse_scene(scene, "");
  const CostEstimate e = estimate_cost(loaded.scene);
  RunOptions opt;
  opt.out_dir = dir.path().string();
  opt.threads = 1;
  const RunStatus st = run_scene(loaded, opt);
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  // No stage with `until`: the expected and the bound are the same stages.
  EXPECT_NEAR(e.expected.simulated_time, 2.0, 1e-9);
  EXPECT_NEAR(e.expected.steps, static_cast<double>(st.step), 1.0);
  EXPECT_NEAR(e.bound.particle_steps, 200.0 * static_cast<double>(st.step), 200.0 * 2);
  EXPECT_EQ(e.expected.frames, 2);
  EXPECT_EQ(st.extra["averaging"].value("frames_written", 0), 2);
  const std::vector<SnapshotInfo> snaps = list_snapshots((dir.path() / "snapshots.h5").string());
  EXPECT_NEAR(e.expected.snapshots, static_cast<double>(snaps.size()), 1.0);
  EXPECT_EQ(e.expected.images, st.extra["render"].value("images_written", 0));
  EXPECT_EQ(e.expected.vtus, st.extra["render"].value("files_written", 0));
  const double measured = static_cast<double>(directory_bytes(dir.path().string()));
  std::printf("[ measured ] small run: %.0f bytes written, %.0f estimated (expected), %.0f "
              "(bound): %s\n",
              measured, e.expected.output_bytes, e.bound.output_bytes,
              to_json(e)["expected"]["output_bytes"].dump().c_str());
  for (const auto& f : fs::recursive_directory_iterator(dir.path())) {
    if (f.is_regular_file()) {
      std::printf("[ measured ]   %s %ju\n", f.path().filename().c_str(), f.file_size());
    }
  }
  EXPECT_GT(e.expected.output_bytes, measured / 2);
  EXPECT_LT(e.expected.output_bytes, measured * 2);
}

}  // namespace
}  // namespace hopper
