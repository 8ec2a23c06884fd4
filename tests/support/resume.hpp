// A run killed and resumed, for the resume tests (tests/run/test_resume.cpp, unit;
// tests/physics/test_resume_kills.cpp, many kills): a small hopper scene with every output, the
// run never interrupted as the reference, and `hopper run` killed with SIGKILL and resumed.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "run/run.hpp"
#include "tests/support/process.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper::test {

namespace fs = std::filesystem;
using nlohmann::json;

// A small hopper with everything a run writes: snapshots with contacts, averaging frames with
// windows of several samples, images of particles, forces and fields, frequent checkpoints.
inline json resume_scene() {
  return json::parse(R"({
    "name": "resume", "seed": 3,
    "hopper": {"diameter": 6, "orifice_diameter": 3, "height": 14},
    "particles": {"fill": {"count": 300, "initial_speed": 0.3}},
    "stages": [{"name": "fill", "duration": 1},
               {"name": "settle", "until": {"kinetic_energy_below": 1e-3}, "max_duration": 3},
               {"name": "discharge", "open_orifice": true, "duration": 6}],
    "output": {"snapshot_interval": 1, "contacts": true, "checkpoint_interval": 0.4},
    "averaging": {"spatial_width": 1.5, "temporal_width": 0.5, "sample_interval": 0.25,
                  "grid": {"spacing": 1}, "azimuthal_samples": 4, "times": [1.5, 4]},
    "render": {"times": [2, 4.5], "width": 160, "height": 120,
               "images": ["particles", "force_network", "weighting_function", "density"]}
  })");
}

class ResumeFixture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("hopper_resume");
    scene_path_ = (dir_->path() / "scene.json").string();
    write_json_file(scene_path_, resume_scene());
    // The run never interrupted, in this process.
    RunOptions o;
    o.out_dir = (dir_->path() / "reference").string();
    o.threads = 2;
    const RunStatus st = run_scene(load_scene_file(scene_path_, {}), o);
    ASSERT_EQ(st.state, RunState::Finished) << st.error;
    ASSERT_GT(st.discharged, 0);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }

  static fs::path reference() { return dir_->path() / "reference"; }

  // `hopper run` into `out`, killed `after` seconds in (or, with pause_ms, as soon as it is
  // half way through a checkpoint: the writer waits there that long), then resumed with
  // `threads` as often as `kills` says; the last resume runs to the end.
  static void kill_and_resume(const fs::path& out, double after, int kills, int threads,
                              int pause_ms = 0) {
    fs::create_directories(out);
    if (pause_ms > 0) {
      setenv("HOPPER_TEST_CHECKPOINT_PAUSE_MS", std::to_string(pause_ms).c_str(), 1);
    }
    std::vector<std::string> args = {"run", scene_path_, "--out", out.string(), "--threads", "2"};
    for (int k = 0; k < kills; ++k) {
      const pid_t pid = spawn_hopper(args, out);
      ASSERT_GT(pid, 0);
      const auto t0 = std::chrono::steady_clock::now();
      const fs::path writing = out / "checkpoint.h5.writing";
      for (;;) {
        std::this_thread::sleep_for(std::chrono::milliseconds(pause_ms > 0 ? 2 : 10));
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (pause_ms > 0 ? (s >= after && fs::exists(writing)) : s >= after) break;
        if (s > 120) break;
      }
      kill(pid, SIGKILL);
      const Process p = wait_for(pid, out);
      if (p.exit_code == 0) break;  // it finished before the kill: nothing to resume
      ASSERT_EQ(p.signal, SIGKILL) << p.err;
      if (!fs::exists(out / "checkpoint.h5")) {
        // Killed before its first checkpoint: a resume has nothing to continue from.
        const Process r = run_hopper({"resume", out.string()}, out);
        EXPECT_EQ(r.exit_code, 1) << r.err;
        EXPECT_NE(r.err.find("no checkpoint"), std::string::npos) << r.err;
        args = {"run", scene_path_, "--out", out.string(), "--threads", "2"};
        continue;
      }
      args = {"resume", out.string(), "--threads", std::to_string(threads)};
    }
    unsetenv("HOPPER_TEST_CHECKPOINT_PAUSE_MS");
    const Process last = run_hopper(args, out);
    ASSERT_EQ(last.exit_code, 0) << last.err;
    EXPECT_EQ(read_status(out.string()).state, RunState::Finished);
  }

  static inline TempDir* dir_ = nullptr;
  static inline std::string scene_path_;
};

}  // namespace hopper::test
