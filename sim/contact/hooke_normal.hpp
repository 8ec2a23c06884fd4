// Linear spring-dashpot normal force (LAMMPS `hooke`), material.normal_model "hooke":
//   f_n = k_n delta_n + gamma_n d(delta_n)/dt,  gamma_n = 2 c_n sqrt(m* k_n)
// k_n the normal stiffness (material.normal_stiffness) [m g / d], c_n (material.normal_damping)
// the damping ratio against critical, as in eq. 4 with the constant tangent stiffness k_n (so the
// same dashpot, sim/contact/normal_dashpot.hpp, serves both models). With omega_0 = sqrt(k_n/m*):
//   contact time  t_c = pi / (omega_0 sqrt(1 - c_n^2))
//   restitution   e   = exp(-pi c_n / sqrt(1 - c_n^2))      (c_n < 1)
// neither of which depends on the impact speed (Hertz: t_c ~ v^(-1/5)). The tangential force
// (Mindlin-Deresiewicz, capped by Coulomb) and the rolling torque take |f_ne| = k_n delta_n as
// they take Hertz's. No history.
//
// The default k_n (default_stiffness) makes a typical impact last as long as Hertz's: two spheres
// of diameter 1 (R* = 1/4, m* = m/2, m = rho_p pi / 6) meeting at speed sqrt(g d), for which Hertz
// gives t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (PHYSICS.md); k_n = m* (pi / t_c)^2. For the
// paper's material (E = 50000, nu = 0.3, rho_p = 6/pi): t_c = 0.0481, k_n = 2135.
#pragma once

#include <cmath>
#include <numbers>

#include "scene/scene.hpp"
#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"

namespace hopper {

struct HookeNormal {
  template <class S>
  struct State {
    S f_ne;  // k_n delta [m g]
  };
  // S is double or LaneDouble (sim/contact/lanes.hpp).
  template <class S>
  [[gnu::always_inline]] static State<S> state(const ContactParams& p, const S& /*r_star*/,
                                               const S& delta) {
    return {p.k_n * delta};
  }
  // 4 m* k_n: the dashpot's -c_n sqrt(4 m* k_n) v_n is -2 c_n sqrt(m* k_n) v_n.
  template <class S>
  [[gnu::always_inline]] static S damping_base(const ContactParams& p, const S& m_star,
                                               const State<S>&) {
    return 4.0 * p.k_n * m_star;
  }
  // k_n delta^2 / 2 [m g d].
  static double energy(const ContactParams& p, double /*r_star*/, double delta) {
    if (delta <= 0) return 0;
    return 0.5 * p.k_n * delta * delta;
  }
  // 1/20 of the (undamped, so shortest) contact time of the two smallest particles.
  static double safe_time_step(const ContactParams& p, const MaterialDef& m, double r_min) {
    const double m_star = 0.5 * m.density * 4.0 / 3.0 * std::numbers::pi * r_min * r_min * r_min;
    return std::numbers::pi * std::sqrt(m_star / p.k_n) / 20.0;
  }
  static constexpr const char* kTimeStepRule =
      "1/20 of the contact time of the two smallest particles";

  // k_n that gives the Hertz contact time of two unit spheres at speed sqrt(g d) (see above).
  static double default_stiffness(const MaterialDef& m) {
    const double e_star = m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
    const double m_star = 0.5 * m.density * std::numbers::pi / 6.0;
    const double r_star = 0.25, v = 1.0;
    const double t_c = 2.868 * std::pow(m_star * m_star / (r_star * e_star * e_star * v), 0.2);
    return m_star * (std::numbers::pi / t_c) * (std::numbers::pi / t_c);
  }
};

}  // namespace hopper
