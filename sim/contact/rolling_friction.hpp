// Rolling friction torque, paper eq. 8:
//   m_n = -min(mu_r |f_n|, mu_r' |w_t|) w_t / |w_t|
// mu_r is a length (0.001 d in the paper), mu_r' a viscous coefficient; w_t is the relative
// angular velocity w_i - w_j projected on the contact plane. The min makes the torque viscous
// (and so smooth) near w_t = 0, where a pure Coulomb torque would chatter.
#pragma once

#include <algorithm>
#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"
#include "sim/vec.hpp"

namespace hopper::rolling {

// Torque on i; j receives its negative. f_n is the magnitude of the total normal force.
// V is Vec3 or LaneVec3 (sim/contact/lanes.hpp).
template <class V, class S = ScalarOf<V>>
inline V torque(const ContactParams& p, const S& f_n, const V& w_rel, const V& n) {
  const V w_t = w_rel - w_rel.dot(n) * n;
  const S w2 = w_t.squaredNorm();
  const S cap = p.mu_r * f_n;
  // Viscous (mu_r' |w_t| below the cap, w_t = 0 included) or capped; the capped side is not
  // used where w_t = 0 and its 0/0 there is discarded.
  const S coef = lane::select(p.mu_r_visc * p.mu_r_visc * w2 <= cap * cap, S(-p.mu_r_visc),
                              S(-cap / lane::sqrt(w2)));
  return coef * w_t;
}

}  // namespace hopper::rolling
