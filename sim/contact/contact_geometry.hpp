// What a contact law needs to know about one contact, for a pair and for a wall alike.
//
// Each struct is a template on its vector type (sim/contact/lanes.hpp): Vec3 for one contact,
// LaneVec3 for a row of SIMD lanes. The names without "Basic" are the one-contact forms.
#pragma once

#include "sim/contact/lanes.hpp"
#include "sim/vec.hpp"

namespace hopper {

template <class V>
struct BasicContactGeometry {
  using S = ScalarOf<V>;
  V n;       // unit normal from j (or the wall) to i
  S delta;   // overlap delta_n = R_i + R_j - |r_i - r_j| [d]
  S r_star;  // R* = R_i R_j / (R_i + R_j); R_i for a wall [d]
  S m_star;  // m* = m_i m_j / (m_i + m_j); m_i for a wall [m]
  V v_rel;   // v_ij of eq. 4: v_i - v_j + w_i x C_ij - w_j x C_ji [sqrt(g d)]
  V w_rel;   // w_i - w_j [1/sqrt(d/g)]
  S arm_i;   // |C_ij|, centre of i to the contact point [d]
  S arm_j;   // |C_ji| (0 for a wall) [d]
};
using ContactGeometry = BasicContactGeometry<Vec3>;

// The geometry of a contact between spheres i and j: n the unit normal from j to i, dist the
// distance of the centres, dv = v_i - v_j. The one definition, for the force loops and the
// outputs alike.
template <class V, class S = ScalarOf<V>>
[[gnu::always_inline]] inline BasicContactGeometry<V> pair_contact_geometry(
    const V& n, const S& dist, const S& ri, const S& rj, const S& mi, const S& mj, const V& dv,
    const V& wi, const V& wj) {
  BasicContactGeometry<V> g;
  g.n = n;
  g.delta = ri + rj - dist;
  // R* = ri rj / (ri + rj) and m* = mi mj / (mi + mj) with one division.
  const S inv = 1.0 / ((ri + rj) * (mi + mj));
  g.r_star = ri * rj * (mi + mj) * inv;
  g.m_star = mi * mj * (ri + rj) * inv;
  // The contact point is the middle of the overlap.
  g.arm_i = ri - 0.5 * g.delta;
  g.arm_j = rj - 0.5 * g.delta;
  // v_ij = v_i - v_j + w_i x C_ij - w_j x C_ji with C_ij = -arm_i n, C_ji = +arm_j n (eq. 4).
  g.v_rel = dv - (g.arm_i * wi + g.arm_j * wj).cross(n);
  g.w_rel = wi - wj;
  return g;
}

// The per-contact history is composed from the sub-models' parts: contact_law.hpp.

// Result of one contact: on i; j receives -force and torque_j.
template <class V>
struct BasicContactForce {
  V force = V::Zero();       // f_ij, total [m g]
  ScalarOf<V> normal = 0.0;  // signed normal force f_n . n (positive pushes i away from j) [m g]
  V torque_i = V::Zero();    // m_ij about the centre of i [m g d]
  V torque_j = V::Zero();    // m_ji about the centre of j [m g d]
};
using ContactForce = BasicContactForce<Vec3>;

}  // namespace hopper
