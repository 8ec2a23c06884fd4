// Hertz normal elastic force, paper eq. 3:
//   f_ne = (4/3) E* sqrt(R*) delta_n^(3/2) n_ij
// E* = E / (2 (1 - nu^2)) the reduced modulus, R* the reduced radius, delta_n the overlap.
// Its tangent stiffness k_n = d|f_ne|/d delta = 2 E* sqrt(R* delta_n) enters the dashpot (eq. 4)
// and its potential (8/15) E* sqrt(R*) delta^(5/2) the energy budget.
#pragma once

#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"

namespace hopper::hertz {

// a = sqrt(R* delta), the contact radius; computed once per contact and shared. S is double or
// LaneDouble (sim/contact/lanes.hpp).
template <class S>
inline S contact_radius(const S& r_star, const S& delta) {
  return lane::sqrt(r_star * delta);
}

// |f_ne| for overlap delta with contact radius a [m g].
template <class S>
inline S force(const ContactParams& p, const S& a, const S& delta) {
  return p.hertz * a * delta;
}

// Elastic energy stored at overlap delta [m g d].
inline double energy(const ContactParams& p, double r_star, double delta) {
  if (delta <= 0) return 0;
  return 0.4 * p.hertz * std::sqrt(r_star * delta) * delta * delta;
}

}  // namespace hopper::hertz
