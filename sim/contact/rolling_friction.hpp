// Rolling friction torque, paper eq. 8:
//   m_n = -min(mu_r |f_n|, mu_r' |w_t|) w_t / |w_t|
// mu_r is a length (0.001 d in the paper), mu_r' a viscous coefficient; w_t is the relative
// angular velocity w_i - w_j projected on the contact plane. The min makes the torque viscous
// (and so smooth) near w_t = 0, where a pure Coulomb torque would chatter.
#pragma once

#include <algorithm>
#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/vec.hpp"

namespace hopper::rolling {

// Torque on i; j receives its negative. f_n is the magnitude of the total normal force.
inline Vec3 torque(const ContactParams& p, double f_n, const Vec3& w_rel, const Vec3& n) {
  const Vec3 w_t = w_rel - w_rel.dot(n) * n;
  const double w2 = w_t.squaredNorm();
  const double cap = p.mu_r * f_n;
  // Viscous branch (mu_r' |w_t| below the cap): no square root needed.
  if (p.mu_r_visc * p.mu_r_visc * w2 <= cap * cap) return -p.mu_r_visc * w_t;
  return (-cap / std::sqrt(w2)) * w_t;
}

}  // namespace hopper::rolling
