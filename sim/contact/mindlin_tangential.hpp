// Tangential force, Mindlin-Deresiewicz before sliding and Coulomb after: paper eq. 5-6.
//
//   f_te = -mu |f_ne| (1 - (1 - min(|xi|, delta_max) / delta_max)^(3/2)) xi/|xi|       (5)
//   f_td = 2 c_t (1.5 mu m* |f_ne| sqrt(1 - |xi|/delta_max) / delta_max)^(1/2) (v x n) x n (6)
//   delta_max = mu delta_n (2 - nu) / (2 (1 - nu))
//
// The paper writes v_ij^t in eq. 5 but defines it as the relative tangential displacement: xi
// is a per-contact spring that grows by v_t dt, is kept in the tangent plane as the contact
// turns, and is capped at delta_max when the contact slides (PHYSICS.md). (v x n) x n = -v_t, so
// the damping opposes the tangential velocity; 1.5 mu |f_ne| sqrt(1 - u) / delta_max is the
// tangent stiffness of eq. 5, so eq. 6 is 2 c_t sqrt(m* k_t): a damping ratio again. It vanishes
// at sliding, where the force is Coulomb's mu |f_ne|.
//
// For small xi, eq. 5 is k_t xi with k_t = 4 E* a (1 - nu) / (2 - nu) = 8 G* a: Mindlin's
// initial tangential stiffness.
#pragma once

#include <cmath>

#include "sim/contact/contact_params.hpp"
#include "sim/contact/lanes.hpp"
#include "sim/vec.hpp"

namespace hopper::mindlin {

// Per-contact history (sim/contact/history.hpp): the spring xi, a displacement of i relative to
// j, so it changes sign when the pair is stored as (j, i).
template <class V>
struct History {
  using S = ScalarOf<V>;
  static constexpr int kSlots = 3;
  V xi = V::Zero();  // [d]

  void to_slots(S* s) const { s[0] = xi.x(), s[1] = xi.y(), s[2] = xi.z(); }
  void from_slots(const S* s) { xi = V(s[0], s[1], s[2]); }
  void flip() { xi = -xi; }
  bool any() const { return xi.squaredNorm() > 0; }
};

// Turns the spring into the current tangent plane (the contact may have rotated since the last
// step) by removing its normal part, as LAMMPS's gran/hooke/history does. The length lost is
// second order in the rotation per step ((v_t dt / R)^2 / 2, about 1e-10 here), so the rescale
// to the old length, a division and a square root per contact, is not worth its cost.
template <class V>
inline void rotate_into_plane(V& xi, const V& n) {
  xi -= xi.dot(n) * n;
}

// Advances the spring by v_t dt and returns the tangential force on i (eq. 5, plus eq. 6 when
// Damping). f_ne is |f_ne|; delta the overlap used for delta_max; v_t the tangential relative
// velocity at the contact. V is Vec3 or LaneVec3 (sim/contact/lanes.hpp): the cases are
// selects, not branches.
template <bool Damping, class V, class S = ScalarOf<V>>
[[gnu::always_inline]] inline V force(const ContactParams& p, const S& m_star, const S& f_ne,
                                      const S& delta, const V& v_t, double dt, V& xi) {
  xi += v_t * S(dt);
  const S d_max = p.mu * p.slip_ratio * delta;
  const S inv_d_max = 1.0 / d_max;
  const S s = lane::sqrt(xi.squaredNorm());
  // Gross sliding: Coulomb, the spring held at delta_max, no damping (eq. 6 vanishes with the
  // root). Otherwise rest = 1 - |xi|/delta_max in (0, 1].
  const auto sliding = s >= d_max;
  const S rest = lane::select(sliding, S(0.0), S(1.0 - s * inv_d_max));
  const S root = lane::sqrt(rest);
  // No displacement (s = 0) has no direction and no elastic force: only the damping of a stuck
  // contact acts. The 0/0 of the other side is discarded.
  const S elastic = lane::select(s == 0.0, S(0.0), S(-p.mu * f_ne * (1.0 - rest * root) / s));
  xi = lane::select(sliding, V(xi * S(d_max / s)), xi);
  V f = lane::select(sliding, V(xi * S(-p.mu * f_ne * inv_d_max)), V(xi * elastic));
  if constexpr (Damping) {
    const S k_t = 1.5 * p.mu * f_ne * root * inv_d_max;
    f -= (2.0 * p.c_t * lane::sqrt(m_star * k_t)) * v_t;
  }
  // delta -> 0 takes delta_max and |f_ne| to 0 together: no force, and nothing to remember. A
  // delta_max so small that its inverse overflows (a denormal overlap, whose |f_ne| need not
  // underflow with it, as a linear spring's does not) is the same limit.
  const auto dead = !(d_max > 0.0) || !(inv_d_max < 1e300) || f_ne <= 0.0;
  xi = lane::select(dead, V(V::Zero()), xi);
  return lane::select(dead, V(V::Zero()), f);
}

// Energy held by the spring: the integral of eq. 5 from 0 to |xi| at the current |f_ne|:
//   mu |f_ne| delta_max (u - (2/5) (1 - (1 - u)^(5/2))),  u = min(|xi| / delta_max, 1).
inline double energy(const ContactParams& p, double f_ne, double delta, const Vec3& xi) {
  const double d_max = p.mu * p.slip_ratio * delta;
  if (!(d_max > 0.0) || f_ne <= 0.0) return 0.0;
  const double u = std::min(xi.norm() / d_max, 1.0);
  const double rest = 1.0 - u;
  return p.mu * f_ne * d_max * (u - 0.4 * (1.0 - rest * rest * std::sqrt(rest)));
}

}  // namespace hopper::mindlin
