// Hertz normal elastic force, paper eq. 3:
//   f_ne = (4/3) E* sqrt(R*) delta_n^(3/2) n_ij
// E* = E / (2 (1 - nu^2)) the reduced modulus, R* the reduced radius, delta_n the overlap.
// Its tangent stiffness k_n = d|f_ne|/d delta = 2 E* sqrt(R* delta_n) enters the dashpot (eq. 4)
// and its potential (8/15) E* sqrt(R*) delta^(5/2) the energy budget. No history.
//
// A normal model (contact_law.hpp lists them; material.normal_model chooses one) gives, for an
// overlap: its State (|f_ne| and what else the law reuses), the dashpot's 4 m* k_n, and the
// energy it stores.
#pragma once

#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"

namespace hopper {

struct HertzNormal {
  template <class S>
  struct State {
    S a;     // contact radius sqrt(R* delta) [d]
    S f_ne;  // |f_ne| [m g]
  };
  // S is double or LaneDouble (sim/contact/lanes.hpp).
  template <class S>
  [[gnu::always_inline]] static State<S> state(const ContactParams& p, const S& r_star,
                                               const S& delta) {
    const S a = lane::sqrt(r_star * delta);
    return {a, p.hertz * a * delta};
  }
  // 4 m* k_n = 8 m* E* a: eq. 4's (8 m* E* sqrt(R* delta))^(1/2) is its square root.
  template <class S>
  [[gnu::always_inline]] static S damping_base(const ContactParams& p, const S& m_star,
                                               const State<S>& n) {
    return 8.0 * p.e_star * m_star * n.a;
  }
  // Elastic energy stored at overlap delta [m g d].
  static double energy(const ContactParams& p, double r_star, double delta) {
    if (delta <= 0) return 0;
    return 0.4 * p.hertz * std::sqrt(r_star * delta) * delta * delta;
  }
  // The largest time step advised for particles of radius r_min and up: 0.1 x the Rayleigh time
  // of the smallest particle (PHYSICS.md; peers that take the largest particle get it wrong).
  static double safe_time_step(const ContactParams&, const MaterialDef& m, double r_min) {
    return 0.1 * rayleigh_time(m, r_min);
  }
  static constexpr const char* kTimeStepRule = "0.1 x the Rayleigh time of the smallest particle";
};

}  // namespace hopper
