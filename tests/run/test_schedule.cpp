// run/schedule.hpp: the one rule for "due at this step", on the simulation and discharge clocks.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "analysis/averager.hpp"
#include "run/schedule.hpp"

namespace hopper {
namespace {

// The readings of step s of a run with time step dt whose orifice opened at step `opened`
// (the discharge clock not running before it when `later`).
StepClock at_step(std::int64_t s, double t, double dt, std::int64_t opened = 0, bool later = false) {
  StepClock c;
  c.step = s;
  c.time = t;
  c.dt = dt;
  if (!later || s >= opened) c.discharge_time = t - static_cast<double>(opened) * dt;
  return c;
}

// Moved from the averager's tests with the sample clock it tested: the simulation samples at the
// step nearest each grid time, once each.
TEST(Schedule, SamplesAtTheStepNearestEachGridTime) {
  AveragingSettings s;
  s.temporal_width = 0.5;
  s.sample_interval = 0.1;
  const SamplePlan p({1, 2}, s);
  Trigger clock = Trigger::at(p.targets(), Clock::Discharge, Trigger::Missed::Drop);
  const double dt = 0.001, half = 0.5 * dt * (1 + 1e-6);
  std::vector<double> taken;
  double t = 0;
  for (int step = 0; step <= 3000; ++step) {
    if (clock.due(at_step(step, t, dt))) taken.push_back(t);
    t += dt;  // accumulated, as the simulation does
  }
  ASSERT_EQ(taken.size(), p.targets().size());
  for (std::size_t k = 0; k < taken.size(); ++k) {
    EXPECT_LE(std::abs(taken[k] - p.targets()[k]), half) << k;
  }
  EXPECT_FALSE(clock.next().has_value());
}

// A generated trigger (the averaging's with averaging.every) fires at the same steps as one
// given the whole list.
TEST(Schedule, AGeneratedTriggerFiresAsTheList) {
  AveragingSettings s;
  s.temporal_width = 0.5;
  s.sample_interval = 0.1;
  s.times = {1.25};
  s.every = 0.7;
  const SamplePlan p(s, 4.0);
  auto plan = std::make_shared<SamplePlan>(p);
  Trigger list = Trigger::at(p.targets(), Clock::Discharge, Trigger::Missed::Drop);
  Trigger made = Trigger::generated([plan](double x) { return plan->next_target(x); },
                                    Clock::Discharge, Trigger::Missed::Drop);
  const double dt = 0.001;
  double t = 0;
  int fired = 0;
  for (int step = 0; step <= 5000; ++step) {
    // The discharge clock starts at step 300.
    const StepClock c = at_step(step, t, dt, 300, true);
    const bool a = list.due(c), b = made.due(c);
    ASSERT_EQ(a, b) << step;
    fired += a;
    t += dt;
  }
  EXPECT_GT(fired, 40);
  EXPECT_FALSE(made.next().has_value());
}

// A periodic trigger whose interval is a whole number of steps fires exactly at the multiples
// (what `step % (interval / dt) == 0` gave before), over a long accumulated clock.
TEST(Schedule, PeriodicTimesAreTheStepsAtTheirMultiples) {
  for (const double interval : {0.1, 5.0, 0.001}) {
    const double dt = 0.001;
    const auto every = static_cast<std::int64_t>(std::llround(interval / dt));
    Trigger tr = Trigger::every(interval, Clock::Simulation);
    double t = 0;
    for (std::int64_t s = 0; s <= 400000; ++s) {
      ASSERT_EQ(tr.due(at_step(s, t, dt)), s % every == 0) << "interval " << interval << " step " << s;
      t += dt;
    }
  }
}

// Times off the step grid: each is due at the step nearest it, several within one step once.
TEST(Schedule, EachTimeAtTheStepNearestIt) {
  const double dt = 0.01;
  Trigger tr = Trigger::at({0.034, 0.036, 0.0551, 0.2}, Clock::Simulation, Trigger::Missed::Late);
  std::vector<std::int64_t> fired;
  for (std::int64_t s = 0; s <= 30; ++s) {
    if (tr.due(at_step(s, static_cast<double>(s) * dt, dt))) fired.push_back(s);
  }
  EXPECT_EQ(fired, (std::vector<std::int64_t>{3, 4, 6, 20}));  // 0.034 -> 3; 0.036 -> 4; ...
  Trigger both = Trigger::at({0.0301, 0.0299}, Clock::Simulation, Trigger::Missed::Late);
  int count = 0;
  for (std::int64_t s = 0; s <= 10; ++s) count += both.due(at_step(s, static_cast<double>(s) * dt, dt)) ? 1 : 0;
  EXPECT_EQ(count, 1);
}

// The discharge clock does not run before a later stage opens the orifice; a time it had
// passed at its first reading is drawn late (images) or dropped (samples).
TEST(Schedule, DischargeClockAndMissedTimes) {
  const double dt = 0.001;
  Trigger late = Trigger::at({0.0, 0.5}, Clock::Discharge, Trigger::Missed::Late);
  Trigger drop = Trigger::at({-0.2, 0.0, 0.5}, Clock::Discharge, Trigger::Missed::Drop);
  std::vector<double> late_at, drop_at;
  // Opens at step 1000 (t = 1); the discharge clock's first reading is 0 there.
  for (std::int64_t s = 0; s <= 2000; ++s) {
    const StepClock c = at_step(s, static_cast<double>(s) * dt, dt, 1000, true);
    if (late.due(c)) late_at.push_back(*c.discharge_time);
    if (drop.due(c)) drop_at.push_back(*c.discharge_time);
  }
  ASSERT_EQ(late_at.size(), 2u);
  EXPECT_NEAR(late_at[0], 0.0, 1e-12);
  EXPECT_NEAR(late_at[1], 0.5, 1e-9);
  // -0.2 was before the discharge began: dropped; 0 and 0.5 taken at their steps.
  ASSERT_EQ(drop_at.size(), 2u);
  EXPECT_NEAR(drop_at[0], 0.0, 1e-12);

  // A clock that starts late (a resumed run): the missed time is drawn at the first reading,
  // and dropped as a sample.
  Trigger late2 = Trigger::at({0.1}, Clock::Simulation, Trigger::Missed::Late);
  Trigger drop2 = Trigger::at({0.1}, Clock::Simulation, Trigger::Missed::Drop);
  EXPECT_TRUE(late2.due(at_step(500, 0.5, dt)));
  EXPECT_FALSE(drop2.due(at_step(500, 0.5, dt)));
  EXPECT_FALSE(drop2.next().has_value());
}

}  // namespace
}  // namespace hopper
