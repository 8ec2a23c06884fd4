#include "run/stage_runner.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hopper {

StageRunner::StageRunner(Simulation& sim, std::vector<StageDef> stages)
    : sim_(sim), stages_(std::move(stages)) {
  if (!done()) begin_stage();
}

StageRunner::StageRunner(Simulation& sim, std::vector<StageDef> stages, const StageRunnerState& s)
    : sim_(sim), stages_(std::move(stages)) {
  if (s.index < 0 || static_cast<std::size_t>(s.index) > stages_.size()) {
    throw std::invalid_argument("stage runner state: stage " + std::to_string(s.index) +
                                " of " + std::to_string(stages_.size()));
  }
  index_ = static_cast<std::size_t>(s.index);
  stage_start_ = s.stage_start;
  stage_start_step_ = s.stage_start_step;
  next_check_step_ = s.next_check_step;
}

StageRunnerState StageRunner::state() const {
  return {static_cast<std::int64_t>(index_), stage_start_, stage_start_step_, next_check_step_};
}

const std::string& StageRunner::stage_name() const {
  static const std::string finished = "finished";
  return done() ? finished : stages_[index_].name;
}

double planned_length(const StageDef& s) {
  if (s.kinetic_energy_below && s.max_duration) return *s.max_duration;
  if (s.duration) return *s.duration;
  return s.max_duration.value_or(0.0);
}

double planned_discharge_duration(const std::vector<StageDef>& stages) {
  const auto opening = std::find_if(stages.begin(), stages.end(),
                                    [](const StageDef& s) { return s.open_orifice; });
  double t = 0;
  for (auto it = opening == stages.end() ? stages.begin() : opening; it != stages.end(); ++it) {
    t += planned_length(*it);
  }
  return t;
}

double StageRunner::stage_length(std::size_t k) const { return planned_length(stages_[k]); }

double StageRunner::planned_duration() const {
  double t = 0;
  for (std::size_t k = 0; k < stages_.size(); ++k) t += stage_length(k);
  return t;
}

double StageRunner::stage_elapsed() const { return sim_.time() - stage_start_; }

double StageRunner::progress() const {
  const double total = planned_duration();
  if (done() || total <= 0) return done() ? 1.0 : 0.0;
  double t = 0;
  for (std::size_t k = 0; k < index_; ++k) t += stage_length(k);
  t += std::min(stage_elapsed(), stage_length(index_));
  return std::clamp(t / total, 0.0, 1.0);
}

void StageRunner::begin_stage() {
  stage_start_ = sim_.time();
  stage_start_step_ = sim_.step_count();
  next_check_step_ = sim_.step_count();
  if (stages_[index_].open_orifice) sim_.open_orifice();
}

void StageRunner::step() {
  if (done()) return;
  sim_.step();
  const StageDef& s = stages_[index_];
  // Stage ends are counted in steps, so that a stage of duration T is round(T / dt) steps.
  const auto steps_in = sim_.step_count() - stage_start_step_;
  auto reached = [&](double length) {
    return static_cast<double>(steps_in) >= std::round(length / sim_.dt());
  };
  bool end = false;
  if (s.kinetic_energy_below) {
    const bool checkable = !s.min_duration || reached(*s.min_duration);
    if (checkable && sim_.step_count() >= next_check_step_) {
      next_check_step_ =
          sim_.step_count() + std::max<std::int64_t>(1, std::llround(check_interval / sim_.dt()));
      end = sim_.kinetic_energy_per_particle() < *s.kinetic_energy_below;
    }
    if (s.max_duration && reached(*s.max_duration)) end = true;
    if (s.duration && reached(*s.duration)) end = true;
  } else if (s.duration) {
    end = reached(*s.duration);
  }
  if (sim_.particles().size() == 0) end = true;  // nothing left to simulate
  if (end) {
    ++index_;
    if (!done()) begin_stage();
  }
}

}  // namespace hopper
