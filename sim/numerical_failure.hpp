// A run that can no longer be trusted: NaN, a particle moving impossibly fast, particles flown
// apart, or overlaps far beyond what the contact law is meant for. `what()` names the particle,
// the time and a safe time step where it can.
#pragma once

#include <string>

#include "scene/failure.hpp"

namespace hopper {

struct NumericalFailure : Failure {
  explicit NumericalFailure(const std::string& what) : Failure(FailureKind::Numerical, what) {}
};

}  // namespace hopper
