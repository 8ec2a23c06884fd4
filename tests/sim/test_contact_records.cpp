// The contact list handed to outputs (Simulation::contacts) agrees with the forces and torques
// the integrator used: summing the records per particle gives back f_i and t_i.
#include <gtest/gtest.h>

#include <map>

#include "sim/sources.hpp"
#include "tests/support/scenes.hpp"

namespace hopper::test {
namespace {

TEST(ContactRecords, SumPerParticleToTheIntegratedForcesAndTorques) {
  Scene s = empty_scene();
  s.material = MaterialDef{};
  all_effects(s);
  s.walls = {plane_wall({0, 0, -0.45}, {0, 0, 1}, 0.5)};
  Random rng(3);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 3; ++k)
        s.particles.list.push_back(sphere(
            {0.93 * i + rng.uniform(-0.02, 0.02), 0.93 * j + rng.uniform(-0.02, 0.02), 0.93 * k},
            rng.uniform(0.9, 1.0), {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)},
            {rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)}));
  Simulation sim(s);
  sim.run_steps(30);
  std::map<std::int64_t, Vec3> f, t;
  for (std::int64_t id : sim.particles().id) f[id] = t[id] = Vec3::Zero();  // Eigen does not
  const auto records = sim.contacts();
  int walls = 0;
  for (const ContactRecord& c : records) {
    f[c.i] += c.force;
    t[c.i] += c.torque_i;
    if (c.j >= 0) {
      f[c.j] -= c.force;
      t[c.j] += c.torque_j;
    } else {
      ++walls;
    }
    // The normal part is along the line of centres (or the wall normal) and no larger than the
    // whole force.
    EXPECT_LE(c.normal_force.norm(), c.force.norm() * (1 + 1e-12) + 1e-300);
  }
  ASSERT_GT(records.size(), 40u);
  ASSERT_GT(walls, 5);
  const Particles& p = sim.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double fs = std::max(1.0, p.f[i].norm()), ts = std::max(1e-3, p.t[i].norm());
    EXPECT_LT((f[p.id[i]] - p.f[i]).norm(), 1e-9 * fs) << "particle " << p.id[i];
    EXPECT_LT((t[p.id[i]] - p.t[i]).norm(), 1e-9 * ts) << "particle " << p.id[i];
  }
}

}  // namespace
}  // namespace hopper::test
