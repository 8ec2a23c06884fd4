// The release of an initial overlap. A packing given as geometry only (a particle list or a text
// file; never a snapshot, which is a physical state) may hold overlaps far beyond what its
// contacts would ever reach: released at once they would explode. Each such contact remembers
// the excess delta_ref present at the start and uses delta_n - delta_ref as its overlap, with
// delta_ref shrinking at kOverlapReleaseSpeed until it is gone. delta_ref = 0 (every contact of
// a fill or a snapshot) stays 0. Not in the paper: a set-up device.
#pragma once

#include "sim/contact/lanes.hpp"

namespace hopper {

// Speed at which an initial overlap is released [sqrt(g d)].
inline constexpr double kOverlapReleaseSpeed = 0.1;
// Overlap of an initial contact kept as it is; the excess is released gradually [R*].
inline constexpr double kInitialOverlapKept = 0.01;

namespace overlap_release {

// Per-contact history (sim/contact/history.hpp): the excess still being released, the same seen
// from either particle.
template <class V>
struct History {
  using S = ScalarOf<V>;
  static constexpr int kSlots = 1;
  S delta_ref = 0.0;  // [d]

  void to_slots(S* s) const { s[0] = delta_ref; }
  void from_slots(const S* s) { delta_ref = s[0]; }
  void flip() {}
  bool any() const { return delta_ref > 0; }
};

// Releases this step's share of the excess (never beyond the overlap itself) and returns the
// overlap the contact law uses [d]. V is Vec3 or LaneVec3 (sim/contact/lanes.hpp).
template <class V, class S = ScalarOf<V>>
[[gnu::always_inline]] inline S overlap(History<V>& h, const S& delta, double dt) {
  h.delta_ref = lane::max(S(0.0), lane::min(S(h.delta_ref - kOverlapReleaseSpeed * dt), delta));
  return delta - h.delta_ref;
}

}  // namespace overlap_release
}  // namespace hopper
