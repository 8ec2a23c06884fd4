// Snapshots built in code for the averaging tests: lattices with chosen contact forces, random
// clouds with random contacts, and a synthetic paper-size packing for the timing.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "analysis/fields.hpp"
#include "sim/snapshot.hpp"
#include "sim/sources.hpp"

namespace hopper::test {

// rho_p = 6/pi: a sphere of diameter 1 has mass 1.
inline constexpr double kUnitDensity = 6 / std::numbers::pi;

inline double sphere_mass(double radius, double rho_p = kUnitDensity) {
  return rho_p * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
}

inline Vec3 random_vector(Random& rng, double scale) {
  return {rng.uniform(-scale, scale), rng.uniform(-scale, scale), rng.uniform(-scale, scale)};
}

// Particles at rest, ids first_id, first_id + 1, ... (not 0-based, so that lookups by id are
// exercised).
inline Snapshot particles_at(const std::vector<Vec3>& pos, const std::vector<double>& radius,
                             std::int64_t first_id = 100) {
  Snapshot s;
  for (std::size_t k = 0; k < pos.size(); ++k) {
    s.id.push_back(first_id + static_cast<std::int64_t>(k));
    s.position.push_back(pos[k]);
    s.radius.push_back(radius[k]);
    s.velocity.push_back(Vec3::Zero());
    s.angular_velocity.push_back(Vec3::Zero());
  }
  s.has_contacts = true;
  return s;
}

// A simple-cubic lattice of spheres of diameter `spacing` (touching), nx * ny * nz, index
// (ix * ny + iy) * nz + iz, the lowest corner at `origin`.
inline Snapshot simple_cubic(int nx, int ny, int nz, double spacing, const Vec3& origin) {
  std::vector<Vec3> pos;
  std::vector<double> radius;
  for (int ix = 0; ix < nx; ++ix)
    for (int iy = 0; iy < ny; ++iy)
      for (int iz = 0; iz < nz; ++iz) {
        pos.push_back(origin + spacing * Vec3(ix, iy, iz));
        radius.push_back(0.5 * spacing);
      }
  return particles_at(pos, radius);
}

// Adds a pair contact between storage indices a and b: force on a, torques, point midway.
inline void add_pair(Snapshot& s, std::size_t a, std::size_t b, const Vec3& force_on_a,
                     const Vec3& torque_a = Vec3::Zero(), const Vec3& torque_b = Vec3::Zero()) {
  ContactRecord c;
  c.i = s.id[a];
  c.j = s.id[b];
  c.force = force_on_a;
  c.normal_force = force_on_a;
  c.torque_i = torque_a;
  c.torque_j = torque_b;
  c.point = 0.5 * (s.position[a] + s.position[b]);
  s.contacts.push_back(c);
}

inline void add_wall(Snapshot& s, std::size_t a, const Vec3& point, const Vec3& force_on_a,
                     const Vec3& torque_a = Vec3::Zero(), int wall = 0) {
  ContactRecord c;
  c.i = s.id[a];
  c.j = -1;
  c.wall = wall;
  c.force = force_on_a;
  c.normal_force = force_on_a;
  c.torque_i = torque_a;
  c.point = point;
  s.contacts.push_back(c);
}

// n spheres of radius 0.4-0.5 scattered in a ball of radius `extent` about `centre` (overlaps
// allowed: the averaging does not care), random velocities and spins when `moving`; contacts
// between pairs closer than `reach` with random forces and torques; wall contacts on a fifth of
// them with random points at distance radius and random forces and torques.
inline Snapshot random_cloud(int n, const Vec3& centre, double extent, std::uint64_t seed,
                             bool moving = true, double reach = 1.1) {
  Random rng(seed);
  std::vector<Vec3> pos;
  std::vector<double> radius;
  while (static_cast<int>(pos.size()) < n) {
    const Vec3 p = random_vector(rng, extent);
    if (p.norm() > extent) continue;
    pos.push_back(centre + p);
    radius.push_back(rng.uniform(0.4, 0.5));
  }
  Snapshot s = particles_at(pos, radius, 7);
  if (moving)
    for (std::size_t k = 0; k < pos.size(); ++k) {
      s.velocity[k] = random_vector(rng, 1.0);
      s.angular_velocity[k] = random_vector(rng, 2.0);
    }
  for (std::size_t a = 0; a < pos.size(); ++a)
    for (std::size_t b = a + 1; b < pos.size(); ++b)
      if ((pos[a] - pos[b]).norm() < reach)
        add_pair(s, a, b, random_vector(rng, 5.0), random_vector(rng, 0.5),
                 random_vector(rng, 0.5));
  for (std::size_t a = 0; a < pos.size(); a += 5) {
    Vec3 dir = random_vector(rng, 1.0);
    dir.normalize();
    add_wall(s, a, pos[a] + radius[a] * dir, random_vector(rng, 5.0), random_vector(rng, 0.5),
             static_cast<int>(a % 3));
  }
  return s;
}

// The snapshot rotated about the z axis by angle a: positions, velocities, spins, forces,
// torques and contact points.
inline Snapshot rotated(const Snapshot& s, double a) {
  const Eigen::Matrix3d q = Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
  Snapshot r = s;
  for (std::size_t k = 0; k < s.position.size(); ++k) {
    r.position[k] = q * s.position[k];
    r.velocity[k] = q * s.velocity[k];
    r.angular_velocity[k] = q * s.angular_velocity[k];
  }
  for (ContactRecord& c : r.contacts) {
    c.force = q * c.force;
    c.normal_force = q * c.normal_force;
    c.torque_i = q * c.torque_i;
    c.torque_j = q * c.torque_j;
    c.point = q * c.point;
  }
  return r;
}

// Every array of a frame, by name (analysis/fields.hpp's list).
inline std::vector<std::pair<std::string, const std::vector<double>*>> arrays_of(
    const FieldFrame& f) {
  std::vector<std::pair<std::string, const std::vector<double>*>> out;
  for (const auto& [name, values] : frame_arrays(f)) out.emplace_back(name, values);
  return out;
}

// Each field's largest difference from `ref` over the grid, relative to the field's scale (its
// largest magnitude in `ref`).
inline std::vector<std::pair<std::string, double>> errors_against(const FieldFrame& f,
                                                                  const FieldFrame& ref) {
  std::vector<std::pair<std::string, double>> out;
  const auto a = arrays_of(f), b = arrays_of(ref);
  for (std::size_t q = 0; q < a.size(); ++q) {
    double scale = 0, worst = 0;
    for (std::size_t i = 0; i < b[q].second->size(); ++i) {
      scale = std::max(scale, std::abs((*b[q].second)[i]));
      worst = std::max(worst, std::abs((*a[q].second)[i] - (*b[q].second)[i]));
    }
    out.emplace_back(a[q].first, scale > 0 ? worst / scale : worst);
  }
  return out;
}

// The ring frame against the reference: each field no farther than `old` (16 probes) and
// within 1e-3 of its scale, the kinetic parts within 5e-2 (test_fields.cpp, FieldRing, says
// why); the errors printed and recorded. Without `hold_motion` the fields that follow from the
// motion (velocity, angular velocity, the kinetic parts) are only recorded.
inline void expect_closer_than(const FieldFrame& ring, const FieldFrame& old, const FieldFrame& ref,
                               bool hold_motion = true) {
  const auto e_ring = errors_against(ring, ref), e_old = errors_against(old, ref);
  for (std::size_t q = 0; q < e_ring.size(); ++q) {
    const std::string& name = e_ring[q].first;
    ::testing::Test::RecordProperty(name + "_ring", std::to_string(e_ring[q].second));
    ::testing::Test::RecordProperty(name + "_16", std::to_string(e_old[q].second));
    std::printf("[ measured ] %-22s ring %.2e  16 azimuths %.2e\n", name.c_str(), e_ring[q].second,
                e_old[q].second);
    const bool kinetic = name.find("kinetic") != std::string::npos;
    if (!hold_motion && (kinetic || name.find("velocity") != std::string::npos)) continue;
    EXPECT_LT(e_ring[q].second, kinetic ? 0.05 : 1e-3) << name;
    EXPECT_LE(e_ring[q].second, e_old[q].second) << name;
  }
}

inline std::vector<WeightedSample> one_sample(const Snapshot& s) {
  return {WeightedSample{std::make_shared<const Snapshot>(s), 1.0}};
}

// A synthetic stand-in for the paper's bed: n spheres of diameter 0.8-1 on a jittered FCC
// lattice filling a cylinder of radius `radius` from z = 0.5 up (number density ~1.55 / d^3,
// about that of a random dense packing, so 24,000 reach z ~ 50), contacts between neighbours
// closer than `touch` with random forces and torques, wall contacts for spheres touching the
// cylinder or the floor.
inline Snapshot synthetic_bed(int n, double radius, std::uint64_t seed, double touch = 0.972) {
  Random rng(seed);
  const double a = 1.372;  // FCC cube edge: 4 / a^3 = 1.55
  const Vec3 basis[4] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  std::vector<Vec3> pos;
  std::vector<double> rad;
  const int half = static_cast<int>(radius / a) + 1;
  for (int iz = 0; static_cast<int>(pos.size()) < n; ++iz)
    for (int ix = -half; ix <= half; ++ix)
      for (int iy = -half; iy <= half; ++iy)
        for (const Vec3& b : basis) {
          if (static_cast<int>(pos.size()) >= n) continue;
          const double r = rng.uniform(0.4, 0.5);
          const Vec3 p = a * (Vec3(ix, iy, iz) + b) + Vec3(0, 0, 0.5) + random_vector(rng, 0.04);
          if (std::hypot(p.x(), p.y()) > radius - r) continue;
          pos.push_back(p);
          rad.push_back(r);
        }
  Snapshot s = particles_at(pos, rad, 0);
  for (std::size_t k = 0; k < pos.size(); ++k) {
    s.velocity[k] = random_vector(rng, 0.5);
    s.angular_velocity[k] = random_vector(rng, 1.0);
  }
  // Neighbour pairs through a hash grid of cell `touch`.
  std::unordered_map<std::int64_t, std::vector<std::size_t>> cells;
  auto key = [&](int x, int y, int z) {
    return (static_cast<std::int64_t>(x + 1000) * 4096 + (y + 1000)) * 4096 + (z + 1000);
  };
  auto cell_of = [&](double c) { return static_cast<int>(std::floor(c / touch)); };
  for (std::size_t k = 0; k < pos.size(); ++k)
    cells[key(cell_of(pos[k].x()), cell_of(pos[k].y()), cell_of(pos[k].z()))].push_back(k);
  for (std::size_t k = 0; k < pos.size(); ++k) {
    const int cx = cell_of(pos[k].x()), cy = cell_of(pos[k].y()), cz = cell_of(pos[k].z());
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells.find(key(cx + dx, cy + dy, cz + dz));
          if (it == cells.end()) continue;
          for (std::size_t j : it->second)
            if (j > k && (pos[j] - pos[k]).norm() < touch)
              add_pair(s, k, j, random_vector(rng, 5.0), random_vector(rng, 0.2),
                       random_vector(rng, 0.2));
        }
    const double rho = std::hypot(pos[k].x(), pos[k].y());
    if (rho > radius - rad[k] - 0.05)
      add_wall(s, k, Vec3(pos[k].x() * radius / rho, pos[k].y() * radius / rho, pos[k].z()),
               random_vector(rng, 5.0), random_vector(rng, 0.2), 0);
    if (pos[k].z() < rad[k] + 0.05)
      add_wall(s, k, Vec3(pos[k].x(), pos[k].y(), 0), random_vector(rng, 5.0),
               random_vector(rng, 0.2), 1);
  }
  return s;
}

}  // namespace hopper::test
