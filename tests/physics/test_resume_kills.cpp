// Exact resume under many kills (issue 12): `hopper run` of a small hopper with every output,
// killed with SIGKILL at 24 random moments: 12 times once at a random moment; 6 times half way
// through writing a checkpoint (the writer waits there, tests/support/resume.hpp); 3 runs killed
// three times over (the resumed process killed again). Each resumed to its end on 1 or 2
// threads and compared to the bit with the run never interrupted: series.csv, every snapshot,
// every fields frame, every image and VTK file.
#include <gtest/gtest.h>

#include <random>

#include "tests/support/resume.hpp"
#include "tests/support/run_compare.hpp"

namespace hopper {
namespace {

using ResumeKills = test::ResumeFixture;

TEST_F(ResumeKills, KilledManyTimesEveryResumeIsTheRunNeverInterrupted) {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> when(0.2, 5.0);
  int kills = 0;
  for (int trial = 0; trial < 12; ++trial, ++kills) {
    const auto out = dir_->path() / ("once" + std::to_string(trial));
    const double after = when(rng);
    kill_and_resume(out, after, 1, 1 + trial % 2);
    test::expect_same_run(reference(), out, "killed once after " + std::to_string(after) + " s");
  }
  for (int trial = 0; trial < 6; ++trial, ++kills) {
    const auto out = dir_->path() / ("in_checkpoint" + std::to_string(trial));
    const double after = when(rng);
    kill_and_resume(out, after, 1, 2, 300);
    test::expect_same_run(reference(), out,
                          "killed in a checkpoint write after " + std::to_string(after) + " s");
  }
  for (int trial = 0; trial < 3; ++trial, kills += 3) {
    const auto out = dir_->path() / ("thrice" + std::to_string(trial));
    const double after = when(rng);
    kill_and_resume(out, after, 3, 1 + trial % 2);
    test::expect_same_run(reference(), out,
                          "killed three times, every " + std::to_string(after) + " s");
  }
  EXPECT_EQ(kills, 27);
}

}  // namespace
}  // namespace hopper
