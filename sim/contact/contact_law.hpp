// The whole contact law of the paper (eq. 3-8), assembled from its sub-models, for one contact
// between two particles or a particle and a wall. Which terms are present is fixed at compile
// time (STYLE.md 3): a term the scene does not call for is absent, not tested per contact.
//
// What is assembled here, and nowhere else: the normal models (material.normal_model), the
// parts of the per-contact history (each declared by its sub-model, sim/contact/history.hpp),
// and the instantiations: every effect set is one compile-time Fx (dispatch_effects), chosen
// once per contact loop. ARCHITECTURE.md "Adding a contact term" says which files a new term
// touches.
#pragma once

#include <algorithm>
#include <cmath>
#include <tuple>
#include <utility>

#include "sim/contact/contact_geometry.hpp"
#include "sim/contact/contact_params.hpp"
#include "sim/contact/hertz_normal.hpp"
#include "sim/contact/history.hpp"
#include "sim/contact/hooke_normal.hpp"
#include "sim/contact/mindlin_tangential.hpp"
#include "sim/contact/normal_dashpot.hpp"
#include "sim/contact/overlap_release.hpp"
#include "sim/contact/rolling_friction.hpp"
#include "sim/effects.hpp"

namespace hopper {

// The normal models, in the order of the scene's NormalModel (Effects::normal is the index).
using NormalModels = std::tuple<HertzNormal, HookeNormal>;
static_assert(std::tuple_size_v<NormalModels> == kNormalModelNames.size());

// The per-contact history: the parts the sub-models keep, laid out in this order (the pair
// batch's slot arrays and the neighbour list's carry-over follow from it).
template <class V>
using BasicContactHistory = ComposedHistory<V, mindlin::History, overlap_release::History>;
using ContactHistory = BasicContactHistory<Vec3>;
static_assert(sizeof(ContactHistory) == ContactHistory::kSlots * sizeof(double),
              "ContactHistory is its slots and nothing else");

// Overlaps beyond this fraction of the smaller radius (the particle's, against a wall) are
// outside what Hertz contact means: the force loops report them as a numerical failure.
inline constexpr double kOverlapLimit = 0.5;

// An effect set at compile time: the normal model and the optional terms.
template <int I>
struct FxOf {
  using Normal = std::tuple_element_t<I / 16, NormalModels>;
  static constexpr bool friction = (I & 1) != 0, normal_damping = (I & 2) != 0,
                        tangential_damping = (I & 4) != 0, rolling = (I & 8) != 0;
};
inline constexpr int kEffectSets = 16 * static_cast<int>(std::tuple_size_v<NormalModels>);

constexpr int effect_index(const Effects& e) {
  return (e.friction ? 1 : 0) | (e.normal_damping ? 2 : 0) | (e.tangential_damping ? 4 : 0) |
         (e.rolling ? 8 : 0) | 16 * e.normal;
}

// Calls fn.template operator()<Normal>() with the normal model of index `normal`.
template <class Fn>
void dispatch_normal_model(int normal, Fn&& fn) {
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    (void)((normal == static_cast<int>(I)
                ? (fn.template operator()<std::tuple_element_t<I, NormalModels>>(), true)
                : false) ||
           ...);
  }(std::make_index_sequence<std::tuple_size_v<NormalModels>>{});
}

// Calls fn.template operator()<FxOf<effect_index(e)>>(): the one switch over effect sets.
template <class Fn>
void dispatch_effects(const Effects& e, Fn&& fn) {
  const int index = effect_index(e);
  [&]<int... I>(std::integer_sequence<int, I...>) {
    (void)((index == I ? (fn.template operator()<FxOf<I>>(), true) : false) || ...);
  }(std::make_integer_sequence<int, kEffectSets>{});
}

// One text of the law for one contact (V = Vec3) and for a row of SIMD lanes (V = LaneVec3,
// sim/pair_batch.hpp): sim/contact/lanes.hpp.
template <class Fx, class V>
[[gnu::always_inline]] inline BasicContactForce<V> contact_force(const ContactParams& p,
                                                                 const BasicContactGeometry<V>& g,
                                                                 BasicContactHistory<V>& h,
                                                                 double dt) {
  using S = ScalarOf<V>;
  using Normal = typename Fx::Normal;
  const S delta = overlap_release::overlap(h, g.delta, dt);
  const auto normal = Normal::state(p, g.r_star, delta);
  const S v_n = g.v_rel.dot(g.n);
  S f_n = normal.f_ne;
  if constexpr (Fx::normal_damping) {
    f_n += normal_dashpot::force(p, Normal::damping_base(p, g.m_star, normal), v_n);
  }

  BasicContactForce<V> out;
  out.normal = f_n;
  out.force = f_n * g.n;
  if constexpr (Fx::friction) {
    mindlin::rotate_into_plane(h.xi, g.n);
    const V v_t = g.v_rel - v_n * g.n;
    const V f_t =
        mindlin::force<Fx::tangential_damping>(p, g.m_star, normal.f_ne, delta, v_t, dt, h.xi);
    out.force += f_t;
    // Eq. 7: m_t = C_ij x f_t with C_ij = -arm_i n; j feels -f_t at C_ji = +arm_j n.
    const V n_x_ft = g.n.cross(f_t);
    out.torque_i = -g.arm_i * n_x_ft;
    out.torque_j = -g.arm_j * n_x_ft;
  }
  if constexpr (Fx::rolling) {
    const V m_r = rolling::torque(p, lane::abs(f_n), g.w_rel, g.n);
    out.torque_i += m_r;
    out.torque_j -= m_r;
  }
  return out;
}

// Elastic energy of a contact (the normal model's potential plus the tangential spring)
// [m g d].
template <class Normal>
double contact_energy(const ContactParams& p, const ContactGeometry& g, const ContactHistory& h,
                      bool friction) {
  const double delta = g.delta - h.delta_ref;
  if (delta <= 0.0) return 0.0;
  double e = Normal::energy(p, g.r_star, delta);
  if (friction) e += mindlin::energy(p, Normal::state(p, g.r_star, delta).f_ne, delta, h.xi);
  return e;
}

}  // namespace hopper
