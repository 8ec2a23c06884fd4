// Constants of one kind of contact (particle-particle, or particle against one wall), derived
// once per run from the material (paper section 2.1; SPEC.md's material keys).
//
// A wall is a body of infinite mass and radius: it uses the same parameters and the same
// contact law, with R* = R_i and m* = m_i (PHYSICS.md), and only its friction differs.
#pragma once

#include <cmath>

#include "scene/scene.hpp"

namespace hopper {

struct ContactParams {
  double e_star = 0;      // E* = E / (2 (1 - nu^2)) [stress], eq. 3
  double hertz = 0;       // (4/3) E* [stress], eq. 3
  double mu = 0;          // sliding friction [-], eq. 5
  double slip_ratio = 0;  // (2 - nu) / (2 (1 - nu)): delta_max = mu delta_n slip_ratio, eq. 5
  double c_n = 0;         // normal damping coefficient [-], eq. 4
  double c_t = 0;         // tangential damping coefficient [-], eq. 6
  double mu_r = 0;        // rolling friction, a length [d], eq. 8
  double mu_r_visc = 0;   // mu_r' of eq. 8 [m d^2 / sqrt(d/g)]
  double k_n = 0;         // linear normal stiffness of hooke [m g / d] (0 with hertz)
};

inline ContactParams make_contact_params(const MaterialDef& m, double friction) {
  ContactParams p;
  const double nu = m.poisson_ratio;
  p.e_star = m.youngs_modulus / (2.0 * (1.0 - nu * nu));
  p.hertz = 4.0 / 3.0 * p.e_star;
  p.mu = friction;
  p.slip_ratio = (2.0 - nu) / (2.0 * (1.0 - nu));
  p.c_n = m.normal_damping;
  p.c_t = m.tangential_damping;
  p.mu_r = m.rolling_friction;
  p.mu_r_visc = m.rolling_stiffness;
  p.k_n = m.normal_stiffness;
  return p;
}

// Rayleigh time of a sphere of radius r (PHYSICS.md):
// T_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)).
inline double rayleigh_time(const MaterialDef& m, double r) {
  const double shear = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
  return M_PI * r * std::sqrt(m.density / shear) / (0.1631 * m.poisson_ratio + 0.8766);
}

}  // namespace hopper
