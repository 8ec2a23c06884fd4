// run/run.hpp resume_run (`hopper resume`): a run stopped, or killed with SIGKILL at random
// moments (also half way through writing a checkpoint, and again while resumed), continues from
// its checkpoint to the result of the run never interrupted, to the bit: series.csv, every
// snapshot and fields frame, every image and VTK file (tests/support/run_compare.hpp), for any
// thread count. The unit label kills a few times; the physics label (KilledManyTimes) 24.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <random>

#include "tests/support/resume.hpp"
#include "tests/support/run_compare.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using Resume = test::ResumeFixture;

TEST_F(Resume, StoppedRunContinuesToTheSameResult) {
  const fs::path out = dir_->path() / "stopped";
  std::atomic<bool> stop{false};
  RunOptions o;
  o.out_dir = out.string();
  o.threads = 1;
  o.stop = &stop;
  // Stop in the discharge, inside the first averaging window.
  o.on_status = [&](const RunStatus& st) {
    if (st.discharge_time > 1.3 && st.stage == "discharge") stop = true;
  };
  o.status_period = 0;
  const RunStatus stopped = run_scene(load_scene_file(scene_path_, {}), o);
  ASSERT_EQ(stopped.state, RunState::Stopped);
  ASSERT_TRUE(fs::exists(out / "checkpoint.h5"));
  RunOptions r;
  r.out_dir = out.string();
  r.threads = 2;
  const RunStatus resumed = resume_run(r);
  ASSERT_EQ(resumed.state, RunState::Finished) << resumed.error;
  EXPECT_EQ(resumed.extra.value("resumed", 0), 1);
  test::expect_same_run(reference(), out, "stopped at discharge time 1.3, resumed on 2 threads");
}

TEST_F(Resume, KilledAtRandomMomentsContinuesToTheSameResult) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> when(0.3, 4.0);
  for (int trial = 0; trial < 3; ++trial) {
    const fs::path out = dir_->path() / ("killed" + std::to_string(trial));
    Resume::kill_and_resume(out, when(rng), 1, 1 + trial % 2);
    test::expect_same_run(reference(), out, "trial " + std::to_string(trial));
  }
  // Killed half way through writing a checkpoint: the one before is whole and is used.
  const fs::path out = dir_->path() / "killed_in_checkpoint";
  Resume::kill_and_resume(out, 1.0, 1, 2, 400);
  test::expect_same_run(reference(), out, "killed in a checkpoint write");
}

TEST_F(Resume, RefusesAChangedSceneAndARunWithoutCheckpoint) {
  const fs::path out = dir_->path() / "refused";
  fs::create_directories(out);
  write_json_file((out / "scene.json").string(), parse_scene(test::resume_scene(), "").resolved);
  RunOptions r;
  r.out_dir = out.string();
  try {
    resume_run(r);
    ADD_FAILURE() << "resumed without a checkpoint";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("no checkpoint"), std::string::npos) << e.what();
  }
  // A run stopped early, whose scene.json is then edited.
  std::atomic<bool> stop{true};
  RunOptions o;
  o.out_dir = out.string();
  o.stop = &stop;
  RunStatus st = run_scene(load_scene_file(scene_path_, {}), o);
  ASSERT_EQ(st.state, RunState::Stopped);
  json edited = read_json_file((out / "scene.json").string());
  edited["time_step"] = 0.0009;
  write_json_file((out / "scene.json").string(), edited);
  try {
    resume_run(r);
    ADD_FAILURE() << "resumed with another scene";
  } catch (const Failure& e) {
    EXPECT_EQ(e.kind, FailureKind::InvalidInput);
    EXPECT_NE(std::string(e.what()).find("not the scene the checkpoint"), std::string::npos);
  }
}

}  // namespace
}  // namespace hopper
