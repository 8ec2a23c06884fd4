// Time bounds in tests: what a release build must meet (a stop within a second), stretched for
// the sanitizer builds of CI (HOPPER_SANITIZED, set by CMake's HOPPER_SANITIZE), which run the
// same code several times slower.
#pragma once

namespace hopper::test {

#ifdef HOPPER_SANITIZED
inline constexpr double kTimeScale = 4.0;
#else
inline constexpr double kTimeScale = 1.0;
#endif

// A stop, a delete, a shutdown: within a second [s].
inline constexpr double kStopWithin = 1.0 * kTimeScale;

}  // namespace hopper::test
