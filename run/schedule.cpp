#include "run/schedule.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hopper {

Trigger Trigger::every(double interval, Clock clock) {
  Trigger t;
  t.clock_ = clock;
  t.interval_ = interval;
  return t;
}

Trigger Trigger::at(std::vector<double> times, Clock clock, Missed missed) {
  Trigger t;
  t.clock_ = clock;
  std::sort(times.begin(), times.end());
  t.times_ = std::move(times);
  t.missed_ = missed;
  return t;
}

void Trigger::set_position(std::int64_t p) {
  const bool list = !periodic() && !generator_;
  if (p < 0 || (list && static_cast<std::size_t>(p) > times_.size())) {
    throw std::invalid_argument("trigger position " + std::to_string(p) + " out of range");
  }
  if (periodic()) {
    next_index_ = p;
  } else if (generator_) {
    // The generated times from the first, passed one by one.
    pending_ = generator_(-INFINITY);
    for (generated_ = 0; generated_ < p; ++generated_) {
      if (!pending_) throw std::invalid_argument("trigger position past the last time");
      pending_ = generator_(*pending_);
    }
  } else {
    next_time_ = static_cast<std::size_t>(p);
  }
}

Trigger Trigger::generated(Generator next_after, Clock clock, Missed missed) {
  Trigger t;
  t.clock_ = clock;
  t.missed_ = missed;
  t.pending_ = next_after(-INFINITY);
  t.generator_ = std::move(next_after);
  return t;
}

std::optional<double> Trigger::next() const {
  if (periodic()) return static_cast<double>(next_index_) * interval_;
  if (generator_) return pending_;
  if (next_time_ < times_.size()) return times_[next_time_];
  return std::nullopt;
}

bool Trigger::due(const StepClock& c) {
  const std::optional<double> reading = c.reading(clock_);
  if (!reading) return false;
  const double r = *reading;
  // Half a step, and a hair more: the accumulated time may round either way of T - dt/2.
  const double half = 0.5 * c.dt * (1 + 1e-6);
  if (periodic()) {
    if (r < static_cast<double>(next_index_) * interval_ - half) return false;
    while (static_cast<double>(next_index_) * interval_ <= r + half) ++next_index_;
    return true;
  }
  bool fire = false;
  if (generator_) {
    for (; pending_ && *pending_ <= r + half; pending_ = generator_(*pending_), ++generated_) {
      const bool missed = *pending_ < r - half;
      if (!missed || missed_ == Missed::Late) fire = true;
    }
    return fire;
  }
  for (; next_time_ < times_.size() && times_[next_time_] <= r + half; ++next_time_) {
    const bool missed = times_[next_time_] < r - half;
    if (!missed || missed_ == Missed::Late) fire = true;
  }
  return fire;
}

}  // namespace hopper
