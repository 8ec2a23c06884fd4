// What a contact law needs to know about one contact, for a pair and for a wall alike.
#pragma once

#include "sim/vec.hpp"

namespace hopper {

struct ContactGeometry {
  Vec3 n;           // unit normal from j (or the wall) to i
  double delta;     // overlap delta_n = R_i + R_j - |r_i - r_j| [d]
  double r_star;    // R* = R_i R_j / (R_i + R_j); R_i for a wall [d]
  double m_star;    // m* = m_i m_j / (m_i + m_j); m_i for a wall [m]
  Vec3 v_rel;       // v_ij of eq. 4: v_i - v_j + w_i x C_ij - w_j x C_ji [sqrt(g d)]
  Vec3 w_rel;       // w_i - w_j [1/sqrt(d/g)]
  double arm_i;     // |C_ij|, centre of i to the contact point [d]
  double arm_j;     // |C_ji| (0 for a wall) [d]
};

// Per-contact state carried from step to step (STYLE.md 5): 32 bytes, aligned with the
// neighbour list and carried across rebuilds by id pair.
struct ContactHistory {
  Vec3 xi{0, 0, 0};      // tangential spring: relative tangential displacement, eq. 5 [d]
  double delta_ref = 0;  // overlap present at the start that is released gradually [d]
};
static_assert(sizeof(ContactHistory) == 32, "ContactHistory is four doubles");

// Result of one contact: on i; j receives -force and torque_j.
struct ContactForce {
  Vec3 force{0, 0, 0};     // f_ij, total [m g]
  double normal = 0;       // signed normal force f_n . n (positive pushes i away from j) [m g]
  Vec3 torque_i{0, 0, 0};  // m_ij about the centre of i [m g d]
  Vec3 torque_j{0, 0, 0};  // m_ji about the centre of j [m g d]
};

}  // namespace hopper
