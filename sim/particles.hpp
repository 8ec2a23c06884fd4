// Particle storage: a structure of arrays (STYLE.md 4). The storage index of a particle changes
// when the neighbour list sorts particles for locality or removes discharged ones; `id` is the
// stable name a particle keeps for the whole run (and in every output file).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/vec.hpp"

namespace hopper {

struct Particles {
  std::vector<std::int64_t> id;
  std::vector<Vec3> x;  // position [d]
  std::vector<Vec3> v;  // velocity [sqrt(g d)]
  std::vector<Vec3> w;  // angular velocity [1/sqrt(d/g)]
  std::vector<Vec3> f;  // force, contacts only (gravity is added by the integrator) [m g]
  std::vector<Vec3> t;  // torque [m g d]
  std::vector<double> radius;       // [d]
  std::vector<double> mass;         // [m]
  std::vector<double> inv_mass;     // [1/m]
  std::vector<double> inv_inertia;  // 1 / (2/5 m r^2) [1/(m d^2)]

  std::size_t size() const { return id.size(); }

  void add(std::int64_t pid, const Vec3& pos, const Vec3& vel, const Vec3& spin, double r,
           double density);
  // Reorders every array: new[k] = old[order[k]]. `order` may be shorter than size() (the rest
  // is dropped).
  void permute(const std::vector<std::uint32_t>& order);

 private:
  // Reused by permute, so that sorting allocates nothing once sizes have settled.
  std::vector<std::int64_t> scratch_id_;
  std::vector<Vec3> scratch_vec_;
  std::vector<double> scratch_scalar_;
};

}  // namespace hopper
