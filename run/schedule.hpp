// When a run's outputs are due (STYLE.md 13, as HOOMD's triggers): every output names the times
// it wants on one of two clocks, and one rule says at which step a time is due.
//
// The rule: a time T is due at the step whose clock reading is nearest T, i.e. the first step
// with reading >= T - dt/2 (within 1e-6 of a step, so that the rounding of the accumulated time
// never moves a time to the next step). Several times within one step are due once.
//
// The clocks: the simulation clock (time since the start) and the discharge clock (time since
// the orifice opened; before a later stage opens it the discharge clock is not running, so
// nothing on it is due: SPEC.md's discharge times mean the discharge).
//
// A time the clock has passed by more than half a step before it was looked at (a time before
// the clock's first reading) is "missed"; each trigger says what then: drawn late at the first
// reading (images), or dropped (samples of a time integral, which must be taken at their time).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

namespace hopper {

enum class Clock { Simulation, Discharge };

// The readings of one step.
struct StepClock {
  std::int64_t step = 0;
  double time = 0;                      // [sqrt(d/g)]
  std::optional<double> discharge_time;  // empty while the discharge clock is not running
  double dt = 0.001;                     // time step [sqrt(d/g)]

  std::optional<double> reading(Clock c) const {
    return c == Clock::Simulation ? std::optional<double>(time) : discharge_time;
  }
};

class Trigger {
 public:
  enum class Missed { Late, Drop };

  Trigger() = default;  // never due
  // interval, 2 interval, ... and 0 (interval > 0).
  static Trigger every(double interval, Clock clock);
  // The given times, in any order.
  static Trigger at(std::vector<double> times, Clock clock, Missed missed);
  // Times made one at a time, for a list too long to hold (the averaging's sample times with
  // averaging.every): next_after(x) is the first time later than x, ascending, or none;
  // next_after(-infinity) the first of all.
  using Generator = std::function<std::optional<double>(double)>;
  static Trigger generated(Generator next_after, Clock clock, Missed missed);

  // Whether a time is due at this step, by the rule above; passes every time it covers. Call
  // once per step, with non-decreasing readings.
  bool due(const StepClock& c);
  // The next time still to come, if any (for periodic triggers always one).
  std::optional<double> next() const;
  // How far it has got (for checkpoints): the index of the next time; set it back on a trigger
  // made the same way.
  std::int64_t position() const {
    return periodic() ? next_index_ : generator_ ? generated_ : static_cast<std::int64_t>(next_time_);
  }
  void set_position(std::int64_t p);

 private:
  Clock clock_ = Clock::Simulation;
  double interval_ = 0;         // > 0: periodic
  std::int64_t next_index_ = 0;  // periodic: the next multiple of interval_
  std::vector<double> times_;    // a list: ascending
  std::size_t next_time_ = 0;
  Generator generator_;          // generated: the next time is pending_
  std::optional<double> pending_;
  std::int64_t generated_ = 0;  // generated times passed
  Missed missed_ = Missed::Late;
  bool periodic() const { return interval_ > 0; }
};

}  // namespace hopper
