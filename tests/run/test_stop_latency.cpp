// Stop means stop (issue 16): a stop takes effect within a second whatever the run is doing:
// stepping, computing an averaging frame, drawing, writing snapshots. run_scene returning means
// every thread of the run has ended (the averager's and the render thread are joined in it),
// so the time to its return is the time until the run uses no CPU. And the files it wrote stay
// readable. Also the disk budget (run/disk_budget.hpp): a run past its budget, or on a disk with
// less free space than the margin, fails with a message saying which, and writes no checkpoint.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>

#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "run/disk_budget.hpp"
#include "run/run.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/timing.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace std::chrono_literals;
using clock_type = std::chrono::steady_clock;

json base_scene() {
  return {{"name", "stop"},
          {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 2.5}, {"height", 20.0}}},
          {"particles", {{"fill", {{"count", 300}, {"initial_speed", 0.5}}}}},
          {"stages",
           {{{"name", "fill"}, {"duration", 0.2}},
            {{"name", "discharge"}, {"open_orifice", true}, {"duration", 1.0e4}}}},
          {"output", {{"snapshot_interval", 0.0}}}};
}

// A run on its own thread, stopped when `ready` says so; the seconds from the stop to its
// return, and the status it returned.
struct Stopped {
  double latency = -1;
  RunStatus status;
  bool became_ready = false;
};

template <class Ready>
Stopped run_and_stop(const json& scene, const fs::path& dir, Ready ready,
                     std::chrono::milliseconds linger = 200ms, bool discard = false) {
  std::atomic<bool> stop{false}, thrown_away{false};
  std::mutex m;
  RunStatus last;
  RunOptions opt;
  opt.out_dir = dir.string();
  opt.threads = 2;
  opt.stop = &stop;
  opt.discard = &thrown_away;
  opt.status_period = 0.05;
  opt.on_status = [&](const RunStatus& s) {
    std::lock_guard<std::mutex> lock(m);
    last = s;
  };
  Stopped out;
  std::atomic<bool> returned{false};
  clock_type::time_point returned_at;
  std::thread t([&] {
    out.status = run_scene(parse_scene(scene, ""), opt);
    returned_at = clock_type::now();
    returned = true;
  });
  const auto deadline = clock_type::now() + 60s;
  while (clock_type::now() < deadline && !returned) {
    RunStatus s;
    {
      std::lock_guard<std::mutex> lock(m);
      s = last;
    }
    if (ready(s)) {
      out.became_ready = true;
      break;
    }
    std::this_thread::sleep_for(5ms);
  }
  std::this_thread::sleep_for(linger);  // well inside the work that was waited for
  if (discard) thrown_away = true;
  const auto stopped_at = clock_type::now();
  stop = true;
  t.join();
  out.latency = std::chrono::duration<double>(returned_at - stopped_at).count();
  return out;
}

int json_int(const RunStatus& s, const char* section, const char* key) {
  if (!s.extra.contains(section)) return 0;
  return s.extra[section].value(key, 0);
}

TEST(StopLatency, DuringTheSimulation) {
  test::TempDir dir("hopper_stop_sim");
  const Stopped r = run_and_stop(base_scene(), dir.path(),
                                 [](const RunStatus& s) { return s.step > 300; });
  ASSERT_TRUE(r.became_ready);
  EXPECT_EQ(r.status.state, RunState::Stopped);
  std::printf("[ measured ] stop during the simulation: %.3f s\n", r.latency);
  EXPECT_LT(r.latency, test::kStopWithin);
  // A stopped run keeps its checkpoint (hopper resume) and a readable series.
  EXPECT_TRUE(fs::exists(dir.path() / "checkpoint.h5"));
  EXPECT_FALSE(read_series((dir.path() / "series.csv").string()).empty());
}

// The scene: a frame of 10^6 azimuths at every grid point takes hours; the stop
// cancels it within one probe's work, nothing half-made is written, the run is stopped (not
// failed).
TEST(StopLatency, DuringAnAveragingFrame) {
  test::TempDir dir("hopper_stop_frame");
  json scene = base_scene();
  scene["averaging"] = {{"spatial_width", 1.0},
                        {"temporal_width", 0.0},
                        {"times", {0.05}},
                        {"azimuthal_samples", 1000000},
                        {"fields", {"density", "velocity", "stress"}}};
  const Stopped r = run_and_stop(scene, dir.path(), [](const RunStatus& s) {
    // the sample taken and out of the queue: the averager thread is in the frame
    return s.extra.contains("averaging") && s.extra["averaging"].value("samples", 0) >= 1 &&
           s.extra["averaging"].value("queued", 1) == 0;
  }, 500ms);
  ASSERT_TRUE(r.became_ready);
  EXPECT_EQ(r.status.state, RunState::Stopped) << r.status.error;
  std::printf("[ measured ] stop during an averaging frame: %.3f s\n", r.latency);
  EXPECT_LT(r.latency, test::kStopWithin);
  EXPECT_EQ(json_int(r.status, "averaging", "frames_written"), 0);
  EXPECT_TRUE(list_field_frames((dir.path() / "fields.h5").string()).empty());
}

// The render thread busy with big images and the queue full (the simulation waits for it):
// what is queued is dropped, the image being drawn is the last.
TEST(StopLatency, DuringRendering) {
  test::TempDir dir("hopper_stop_render");
  json scene = base_scene();
  json times = json::array();
  for (int k = 0; k < 200; ++k) times.push_back(0.01 * k);
  scene["render"] = {{"times", times},
                     {"images", {"particles", "velocity_vectors", "force_network",
                                 "weighting_function"}},
                     {"width", 2048},
                     {"height", 2048}};
  const Stopped r = run_and_stop(scene, dir.path(), [](const RunStatus& s) {
    return json_int(s, "render", "images_written") >= 2;
  });
  ASSERT_TRUE(r.became_ready);
  EXPECT_EQ(r.status.state, RunState::Stopped);
  std::printf("[ measured ] stop while drawing (2048 x 2048 images, queue full): %.3f s, %d jobs "
              "dropped\n",
              r.latency, json_int(r.status, "render", "cancelled"));
  EXPECT_LT(r.latency, test::kStopWithin);
  EXPECT_GT(json_int(r.status, "render", "cancelled"), 0);
  // Every image there is whole: written under another name and renamed.
  for (const auto& e : fs::directory_iterator(dir.path() / "images")) {
    EXPECT_EQ(e.path().extension(), ".png") << e.path();
  }
}

// A snapshot with contacts at every step: the simulation thread is mostly in HDF5 appends.
// The stop lands within one append, and snapshots.h5 reads back whole.
TEST(StopLatency, DuringSnapshotWrites) {
  test::TempDir dir("hopper_stop_write");
  json scene = base_scene();
  scene["particles"]["fill"]["count"] = 2000;
  scene["hopper"] = {{"diameter", 10.0}, {"orifice_diameter", 4.0}, {"height", 60.0}};
  scene["output"] = {{"snapshot_interval", 0.001}, {"contacts", true}};
  const Stopped r = run_and_stop(scene, dir.path(), [](const RunStatus& s) {
    return s.step > 50;
  });
  ASSERT_TRUE(r.became_ready);
  EXPECT_EQ(r.status.state, RunState::Stopped);
  std::printf("[ measured ] stop during snapshot writes (2,000 spheres with contacts every "
              "step): %.3f s\n",
              r.latency);
  EXPECT_LT(r.latency, test::kStopWithin);
  const std::string path = (dir.path() / "snapshots.h5").string();
  const std::vector<SnapshotInfo> stored = list_snapshots(path);
  ASSERT_GT(stored.size(), 50u);
  // The last one reads back whole, contacts and all.
  const Snapshot last = read_snapshot(path, stored.back().key);
  EXPECT_EQ(last.id.size(), 2000u);
  EXPECT_TRUE(last.has_contacts);
}

// A deleted run (discard): no checkpoint is written at the stop.
TEST(StopLatency, DiscardWritesNoCheckpoint) {
  test::TempDir dir("hopper_stop_discard");
  json scene = base_scene();
  scene["output"] = {{"snapshot_interval", 0.0}, {"checkpoint_interval", 1.0e4}};
  const Stopped r = run_and_stop(
      scene, dir.path(), [](const RunStatus& s) { return s.step > 100; }, 50ms, true);
  EXPECT_EQ(r.status.state, RunState::Stopped);
  EXPECT_LT(r.latency, test::kStopWithin);
  EXPECT_FALSE(fs::exists(dir.path() / "checkpoint.h5"));
}

RunStatus run_with_disk(const json& scene, const fs::path& dir, const DiskLimits& disk) {
  RunOptions opt;
  opt.out_dir = dir.string();
  opt.threads = 1;
  opt.status_period = 0.05;
  opt.disk = disk;
  opt.disk_check_period = 0.05;
  return run_scene(parse_scene(scene, ""), opt);
}

// Snapshots every 0.01 of a run that would write tens of MB: past a budget of 2 MB it fails
// with the budget in its message, the directory a little over it (by what it wrote between two
// looks), not at the tens of MB.
TEST(DiskBudget, ARunPastItsBudgetFails) {
  test::TempDir dir("hopper_budget");
  json scene = base_scene();
  scene["stages"][1]["duration"] = 30.0;
  scene["output"] = {
      {"snapshot_interval", 0.01}, {"contacts", true}, {"checkpoint_interval", 1.0e4}};
  DiskLimits disk;
  disk.max_output_bytes = 2'000'000;
  const RunStatus st = run_with_disk(scene, dir.path(), disk);
  EXPECT_EQ(st.state, RunState::Failed);
  ASSERT_TRUE(st.failure);
  EXPECT_EQ(*st.failure, FailureKind::InputOutput);
  EXPECT_NE(st.error.find("output budget exceeded"), std::string::npos) << st.error;
  EXPECT_NE(st.error.find("--max-output-bytes"), std::string::npos) << st.error;
  const std::uint64_t used = directory_bytes(dir.path().string());
  std::printf("[ measured ] budget 2 MB: the run failed at %llu bytes (t = %.2f)\n",
              static_cast<unsigned long long>(used), st.time);
  EXPECT_GT(used, 2'000'000u);
  EXPECT_LT(used, 8'000'000u);
  EXPECT_LT(st.time, 29.0);
  EXPECT_FALSE(fs::exists(dir.path() / "checkpoint.h5")) << "a run out of budget wrote more";
  EXPECT_EQ(read_status(dir.path().string()).state, RunState::Failed);
}

// The disk's free space falls below the margin while the run goes: it fails saying so.
TEST(DiskBudget, ARunFailsWhenTheDiskRunsShort) {
  test::TempDir dir("hopper_disk_short");
  std::atomic<std::uint64_t> free{10'000'000'000ull};
  DiskLimits disk;
  disk.min_free_bytes = 1'000'000'000ull;
  disk.free_space = [&](const std::string&) { return free.load(); };
  json scene = base_scene();
  std::thread shrink([&] {
    std::this_thread::sleep_for(300ms);
    free = 500'000'000ull;
  });
  const auto t0 = clock_type::now();
  const RunStatus st = run_with_disk(scene, dir.path(), disk);
  const double took = std::chrono::duration<double>(clock_type::now() - t0).count();
  shrink.join();
  EXPECT_EQ(st.state, RunState::Failed);
  EXPECT_NE(st.error.find("disk space short"), std::string::npos) << st.error;
  EXPECT_NE(st.error.find("--min-free-bytes"), std::string::npos) << st.error;
  EXPECT_LT(took, 2.0 * test::kTimeScale);
}

}  // namespace
}  // namespace hopper
