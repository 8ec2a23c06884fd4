// The whole contact law of the paper (eq. 3-8), assembled from its sub-models, for one contact
// between two particles or a particle and a wall. Which terms are present is fixed at compile
// time (STYLE.md 3): a term the scene does not call for is absent, not tested per contact.
//
// Adding a term: write its model as a header of pure functions in sim/contact/, add a template
// flag here and to Effects (sim/effects.hpp), and instantiate it in sim/force_kernels.cpp.
#pragma once

#include <algorithm>
#include <cmath>

#include "sim/contact/contact_geometry.hpp"
#include "sim/contact/contact_params.hpp"
#include "sim/contact/hertz_normal.hpp"
#include "sim/contact/mindlin_tangential.hpp"
#include "sim/contact/normal_dashpot.hpp"
#include "sim/contact/rolling_friction.hpp"

namespace hopper {

// Speed at which an overlap present at the start (a list or text-file packing; never a
// snapshot) is released, instead of all at once as an explosion [sqrt(g d)].
inline constexpr double kOverlapReleaseSpeed = 0.1;
// Overlaps beyond this fraction of the smaller radius (the particle's, against a wall) are
// outside what Hertz contact means: the force loops report them as a numerical failure.
inline constexpr double kOverlapLimit = 0.5;
// Overlap of an initial contact kept as it is; the excess is released gradually [R*].
inline constexpr double kInitialOverlapKept = 0.01;

// One text of the law for one contact (V = Vec3) and for a row of SIMD lanes (V = LaneVec3,
// sim/pair_batch.hpp): sim/contact/lanes.hpp.
template <bool Friction, bool NormalDamping, bool TangentialDamping, bool Rolling, class V>
[[gnu::always_inline]] inline BasicContactForce<V> contact_force(const ContactParams& p,
                                                                 const BasicContactGeometry<V>& g,
                                                                 BasicContactHistory<V>& h,
                                                                 double dt) {
  using S = ScalarOf<V>;
  // An initial overlap is released at kOverlapReleaseSpeed (and never beyond the overlap
  // itself); delta_ref = 0, every contact of a fill or a snapshot, stays 0.
  h.delta_ref = lane::max(S(0.0), lane::min(S(h.delta_ref - kOverlapReleaseSpeed * dt), g.delta));
  const S delta = g.delta - h.delta_ref;
  const S a = hertz::contact_radius(g.r_star, delta);
  const S f_ne = hertz::force(p, a, delta);
  const S v_n = g.v_rel.dot(g.n);
  S f_n = f_ne;
  if constexpr (NormalDamping) f_n += normal_dashpot::force(p, g.m_star, a, v_n);

  BasicContactForce<V> out;
  out.normal = f_n;
  out.force = f_n * g.n;
  if constexpr (Friction) {
    mindlin::rotate_into_plane(h.xi, g.n);
    const V v_t = g.v_rel - v_n * g.n;
    const V f_t = mindlin::force<TangentialDamping>(p, g.m_star, f_ne, delta, v_t, dt, h.xi);
    out.force += f_t;
    // Eq. 7: m_t = C_ij x f_t with C_ij = -arm_i n; j feels -f_t at C_ji = +arm_j n.
    const V n_x_ft = g.n.cross(f_t);
    out.torque_i = -g.arm_i * n_x_ft;
    out.torque_j = -g.arm_j * n_x_ft;
  }
  if constexpr (Rolling) {
    const V m_r = rolling::torque(p, lane::abs(f_n), g.w_rel, g.n);
    out.torque_i += m_r;
    out.torque_j -= m_r;
  }
  return out;
}

// Elastic energy of a contact (normal Hertz potential plus the tangential spring) [m g d].
inline double contact_energy(const ContactParams& p, const ContactGeometry& g,
                             const ContactHistory& h, bool friction) {
  const double delta = g.delta - h.delta_ref;
  if (delta <= 0.0) return 0.0;
  double e = hertz::energy(p, g.r_star, delta);
  if (friction) {
    const double f_ne = hertz::force(p, hertz::contact_radius(g.r_star, delta), delta);
    e += mindlin::energy(p, f_ne, delta, h.xi);
  }
  return e;
}

}  // namespace hopper
