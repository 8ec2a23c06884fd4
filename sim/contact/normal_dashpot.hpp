// Normal viscous damping, paper eq. 4:
//   f_nd = -c_n (8 m* E* sqrt(R* delta_n))^(1/2) (v_ij . n_ij) n_ij
// which is -2 c_n sqrt(m* k_n) v_n with k_n the normal model's tangent stiffness: a damping
// ratio against the local critical damping, so the restitution coefficient does not depend on
// the impact speed (Hertz: c_n = 0.3 gives e = 0.3352, PHYSICS.md). Not clamped: like the paper
// and LIGGGHTS, the total normal force may briefly pull at the end of a damped contact.
#pragma once

#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"

namespace hopper::normal_dashpot {

// Signed normal damping force along n (positive pushes i away from j) for normal relative
// velocity v_n = v_ij . n; base = 4 m* k_n from the normal model (its damping_base) [m g].
template <class S>
inline S force(const ContactParams& p, const S& base, const S& v_n) {
  return -p.c_n * lane::sqrt(base) * v_n;
}

}  // namespace hopper::normal_dashpot
