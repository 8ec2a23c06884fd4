// Small synthetic inputs for the render tests, placed so that the regions of an image are
// unambiguous: section particles in the lower left of a hopper of radius 5, particles off the
// section (|y| > 0.5) in the lower right, and a field whose maximum sits in one corner.
#pragma once

#include <cmath>
#include <cstdint>

#include "analysis/fields.hpp"
#include "render/images.hpp"
#include "sim/snapshot.hpp"

namespace hopper::test {

inline Outline test_outline() {
  Outline o;
  o.present = true;
  o.radius = 5;
  o.z_bottom = 0;
  o.z_top = 12;
  o.has_bottom = true;
  o.orifice_radius = 1.5;
  return o;
}

inline ImageOptions small_options(int w = 200, int h = 150) {
  ImageOptions o;
  o.width = w;
  o.height = h;
  o.outline = test_outline();
  return o;
}

inline void add_particle(Snapshot& s, std::int64_t id, Vec3 x, Vec3 v, double r = 0.5) {
  s.id.push_back(id);
  s.radius.push_back(r);
  s.position.push_back(x);
  s.velocity.push_back(v);
  s.angular_velocity.push_back(Vec3(0, 0.1 * static_cast<double>(id), 0));
}

// A 3 x 3 block of touching section particles centred at (-3, 0, 2) (x, z in [-4, -2] and
// [1, 3] for the centres), moving down; a 3 x 3 block off the section at (3, 2.0, 2); contacts
// between the section neighbours, a wall contact of the lowest left one with the bottom, and
// contacts among the off-section block.
inline Snapshot synthetic_snapshot() {
  Snapshot s;
  s.time = 35;
  s.discharge_time = 10;
  s.step = 35000;
  std::int64_t id = 0;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      add_particle(s, id++, Vec3(-4 + a, 0.0, 1 + b), Vec3(0.1 * a, 0, -1.0 - 0.5 * b));
    }
  }
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      add_particle(s, id++, Vec3(2 + a, 2.0, 1 + b), Vec3(0, 0, -2.0));
    }
  }
  s.has_contacts = true;
  const auto contact = [&](std::int64_t i, std::int64_t j, double f) {
    ContactRecord c;
    c.i = i;
    c.j = j;
    const Vec3 pi = s.position[static_cast<std::size_t>(i)];
    const Vec3 pj = j >= 0 ? s.position[static_cast<std::size_t>(j)] : Vec3(pi.x(), pi.y(), 0.0);
    const Vec3 n = (pj - pi).normalized();
    c.normal_force = -f * n;
    c.force = c.normal_force + Vec3(0.01 * f, 0, 0);
    c.point = j >= 0 ? Vec3(0.5 * (pi + pj)) : pj;
    c.wall = j >= 0 ? -1 : 1;
    s.contacts.push_back(c);
  };
  // Section block: vertical neighbours (a fixed, b -> b+1) and horizontal ones.
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      const std::int64_t i = 3 * a + b;
      if (b < 2) contact(i, i + 1, 1.0 + static_cast<double>(i));
      if (a < 2) contact(i, i + 3, 2.0);
    }
  }
  contact(0, -1, 5.0);  // the bottom wall
  for (std::int64_t i = 9; i < 17; ++i) contact(i, i + 1, 3.0);
  return s;
}

// A frame on r in [0, 5], z in [0, 10] (spacing 0.5) with every field: density 1 except a
// bump to 3 near (r, z) = (4, 8); velocity (u_r, u_z) = (-r/20, -z/10); each component an image
// shows has its maximum somewhere else: stress_zz = -(10 - z) (top), stress_rr = -r (axis),
// stress_rz = r/10 (wall), couple_stress_rtheta = r/100 (wall), couple_stress_ztheta =
// (10 - z)/100 (bottom).
inline FieldFrame synthetic_frame() {
  FieldFrame f;
  f.time = 35;
  f.discharge_time = 10;
  for (int k = 0; k <= 10; ++k) f.r.push_back(0.5 * k);
  for (int k = 0; k <= 20; ++k) f.z.push_back(0.5 * k);
  f.nr = f.r.size();
  f.nz = f.z.size();
  const std::size_t n = f.nr * f.nz;
  f.density.assign(n, 1.0);
  f.velocity.assign(n * 3, 0.0);
  f.angular_velocity.assign(n * 3, 0.0);
  f.spin_supply.assign(n * 3, 0.0);
  f.stress.assign(n * 9, 0.0);
  f.couple_stress.assign(n * 9, 0.0);
  for (std::size_t iz = 0; iz < f.nz; ++iz) {
    for (std::size_t ir = 0; ir < f.nr; ++ir) {
      const std::size_t p = iz * f.nr + ir;
      const double r = f.r[ir], z = f.z[iz];
      f.density[p] = 1.0 + 2.0 * std::exp(-((r - 4) * (r - 4) + (z - 8) * (z - 8)));
      f.velocity[p * 3 + 2] = -z / 10;
      f.velocity[p * 3 + 0] = -0.05 * r;
      f.angular_velocity[p * 3 + 1] = 0.01 * r;
      f.stress[p * 9 + 8] = -(10 - z);
      f.stress[p * 9 + 0] = -r;
      f.stress[p * 9 + 2] = f.stress[p * 9 + 6] = r / 10;
      f.stress[p * 9 + 4] = -0.5 * (10 - z);
      f.couple_stress[p * 9 + 1] = 0.01 * r;
      f.couple_stress[p * 9 + 7] = 0.01 * (10 - z);
    }
  }
  f.stress_kinetic.assign(n * 9, 0.0);
  f.stress_contact = f.stress;
  f.stress_wall.assign(n * 9, 0.0);
  f.couple_stress_kinetic.assign(n * 9, 0.0);
  f.couple_stress_contact = f.couple_stress;
  f.couple_stress_wall.assign(n * 9, 0.0);
  return f;
}

}  // namespace hopper::test
