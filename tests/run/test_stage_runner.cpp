// run/stage_runner.*: stages end after round(duration / dt) steps; an `until` stage ends at the
// first kinetic-energy check below its bound once min_duration has passed, and at max_duration
// at the latest; a stage with open_orifice opens it as it begins, and it stays open; a run with
// no particles left ends.
#include <gtest/gtest.h>

#include <vector>

#include "run/stage_runner.hpp"
#include "tests/support/scenes.hpp"

namespace hopper {
namespace {

StageDef timed(const char* name, double duration, bool open = false) {
  StageDef s;
  s.name = name;
  s.duration = duration;
  s.open_orifice = open;
  return s;
}

StageDef until(const char* name, double ke, double min_duration, double max_duration) {
  StageDef s;
  s.name = name;
  s.kinetic_energy_below = ke;
  s.min_duration = min_duration;
  s.max_duration = max_duration;
  return s;
}

// One sphere in open space, at rest or moving.
Scene one_sphere(Vec3Array v, Vec3Array gravity = {0, 0, 0}) {
  Scene s = test::empty_scene();
  s.gravity = gravity;
  test::all_effects(s);
  s.particles.list = {test::sphere({0, 0, 10}, 1.0, v)};
  return s;
}

TEST(StageRunner, TimedStagesLastTheirStepsAndOpenTheOrifice) {
  Simulation sim(one_sphere({0, 0, 0}));
  StageRunner runner(sim, {timed("fill", 0.25), timed("discharge", 0.5, true), timed("after", 0.1)});
  EXPECT_FALSE(sim.orifice_open());
  EXPECT_EQ(runner.stage_name(), "fill");
  std::vector<std::int64_t> changes;
  std::size_t stage = runner.stage_index();
  double progress = 0;
  while (!runner.done()) {
    runner.step();
    EXPECT_GE(runner.progress(), progress);
    progress = runner.progress();
    if (runner.stage_index() != stage) {
      changes.push_back(sim.step_count());
      stage = runner.stage_index();
      if (stage == 1) {
        EXPECT_TRUE(sim.orifice_open());
        EXPECT_NEAR(sim.orifice_opened_at(), 0.25, 1e-12);
        EXPECT_NEAR(sim.discharge_time(), 0.0, 1e-12);
      }
    }
  }
  EXPECT_EQ(changes, (std::vector<std::int64_t>{250, 750, 850}));
  EXPECT_TRUE(sim.orifice_open()) << "once open it stays open";
  EXPECT_EQ(runner.stage_name(), "finished");
  EXPECT_DOUBLE_EQ(runner.progress(), 1.0);
  EXPECT_NEAR(runner.planned_duration(), 0.85, 1e-12);
}

TEST(StageRunner, UntilEndsAtTheFirstCheckBelowAfterMinDuration) {
  // At rest: the kinetic energy is below any bound, so the stage ends at the first check once
  // min_duration (0.3) has passed.
  Simulation rest(one_sphere({0, 0, 0}));
  StageRunner a(rest, {until("settle", 1e-6, 0.3, 5.0)});
  while (!a.done()) a.step();
  EXPECT_EQ(rest.step_count(), 300);

  // Moving at 1: above the bound at every check, so it runs to max_duration.
  Simulation moving(one_sphere({1, 0, 0}));
  StageRunner b(moving, {until("settle", 1e-6, 0.0, 0.4)});
  while (!b.done()) b.step();
  EXPECT_EQ(moving.step_count(), 400);

  // A bound above a slow sphere's energy: it ends at the first check once min_duration has
  // passed, at most one check interval after it.
  Simulation slow(one_sphere({0.001, 0, 0}));
  StageRunner c(slow, {until("settle", 1e-3, 0.12, 5.0)});
  c.check_interval = 0.05;
  while (!c.done()) c.step();
  EXPECT_GE(slow.step_count(), 120);
  EXPECT_LE(slow.step_count(), 120 + 50);
}

TEST(StageRunner, NoParticlesLeftEndsTheStage) {
  // A sphere falling fast below removal_z (-5 by default) leaves; the long stage then ends.
  Scene s = one_sphere({0, 0, -40}, {0, 0, -1});
  Simulation sim(s);
  StageRunner runner(sim, {timed("discharge", 100.0, true)});
  while (!runner.done()) runner.step();
  EXPECT_EQ(sim.particles().size(), 0u);
  EXPECT_EQ(sim.discharged(), 1);
  EXPECT_LT(sim.time(), 1.0);
}

}  // namespace
}  // namespace hopper
