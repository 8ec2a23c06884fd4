// Validation against closed forms beyond single impacts (PHYSICS.md): sliding to rolling,
// rolling friction, free fall, Newton's third law, and a settled column carried by its walls.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/scene_json.hpp"
#include "sim/sources.hpp"
#include "tests/support/scenes.hpp"
#include "tests/support/series_csv.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper::test {
namespace {

// A sphere resting on the plane z = 0 under gravity, at its static overlap.
Scene sphere_on_floor(double r, double mu, double mu_r, Vec3Array v, Vec3Array w) {
  Scene s = empty_scene();
  s.gravity = {0, 0, -1};
  s.material.friction = mu;
  s.material.rolling_friction = mu_r;
  s.material.normal_damping = 0.3;  // kills the vertical ringing of the static contact
  s.material.tangential_damping = 0.3;
  all_effects(s);
  const double m = 8.0 * r * r * r;  // density 6/pi
  const double e_star = e_star_of(s.material);
  const double delta = std::pow(m / (4.0 / 3.0 * e_star * std::sqrt(r)), 2.0 / 3.0);
  s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, mu)};
  s.particles.list = {sphere({0, 0, r - delta}, 2 * r, v, w)};
  return s;
}

// A sphere sliding without spin reaches rolling at u = 5 u0 / 7 after t = 2 u0 / (7 mu g).
TEST(SlidingToRolling, ReachesFiveSeventhsAtThePredictedTime) {
  const double r = 0.5, mu = 0.3, u0 = 1.0;
  Scene s = sphere_on_floor(r, mu, 0.0, {u0, 0, 0}, {0, 0, 0});
  Simulation sim(s);
  const double t_roll = 2.0 * u0 / (7.0 * mu);
  double t_found = -1;
  while (sim.time() < 2.0 * t_roll) {
    sim.step();
    const Particles& p = sim.particles();
    const double slip = p.v[0].x() - p.w[0].y() * r;  // contact point speed
    if (t_found < 0 && slip < 1e-3 * u0) t_found = sim.time();
  }
  ASSERT_GT(t_found, 0) << "never reached rolling";
  EXPECT_NEAR(t_found, t_roll, 0.02 * t_roll);
  EXPECT_NEAR(sim.particles().v[0].x(), 5.0 * u0 / 7.0, 0.02 * 5.0 * u0 / 7.0);
  EXPECT_NEAR(sim.particles().w[0].y() * r, 5.0 * u0 / 7.0, 0.02 * 5.0 * u0 / 7.0);
}

// Rolling friction torque mu_r |f_n| decelerates a rolling sphere at (5/7) mu_r g / R.
TEST(RollingFriction, DeceleratesAtFiveSeventhsMuROverR) {
  const double r = 0.5, mu = 0.6, u0 = 1.0;
  for (double mu_r : {0.001, 0.01}) {
    Scene s = sphere_on_floor(r, mu, mu_r, {u0, 0, 0}, {0, u0 / r, 0});
    Simulation sim(s);
    sim.run_steps(500);  // let the contact settle
    const double t0 = sim.time(), v0 = sim.particles().v[0].x();
    sim.run_steps(5000);
    const double a = (v0 - sim.particles().v[0].x()) / (sim.time() - t0);
    const double expected = 5.0 / 7.0 * mu_r / r;
    EXPECT_NEAR(a, expected, 0.02 * expected) << "mu_r " << mu_r;
  }
}

// Free fall: velocity Verlet is exact for a constant force, so the path is the ballistic one to
// round-off.
TEST(FreeFall, ExactBallisticPath) {
  Scene s = empty_scene();
  s.gravity = {0.1, -0.2, -1.0};
  all_effects(s);
  s.particles.list = {sphere({1, 2, 3}, 1.0, {0.5, 0.25, 2.0}, {0, 0, 1})};
  s.time_step = 0.001;
  Simulation sim(s);
  sim.run_steps(3000);
  const double t = sim.time();
  const Vec3 x0(1, 2, 3), v0(0.5, 0.25, 2.0), g(0.1, -0.2, -1.0);
  const Vec3 expected = x0 + v0 * t + 0.5 * g * t * t;
  EXPECT_NEAR(t, 3.0, 1e-12);
  EXPECT_LT((sim.particles().x[0] - expected).norm(), 1e-10);
  EXPECT_LT((sim.particles().v[0] - (v0 + g * t)).norm(), 1e-11);
  EXPECT_EQ(sim.particles().w[0], Vec3(0, 0, 1));  // no torque, spin untouched
}

// Newton's third law, and the balance of moments: in a compressed random cluster with the full
// model, the contact forces sum to zero and so does the total moment sum(x_i x f_i + t_i).
TEST(ThirdLaw, ContactForcesAndMomentsSumToZero) {
  Scene s = empty_scene();
  s.material = MaterialDef{};  // the paper's full model
  all_effects(s);
  Random rng(7);
  // A jittered lattice closer than the diameters: every neighbour pair overlaps, by up to 30%
  // of a radius, and moves with random velocities and spins.
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      for (int k = 0; k < 6; ++k) {
        auto jit = [&] { return rng.uniform(-0.03, 0.03); };
        s.particles.list.push_back(
            sphere({0.92 * i + jit(), 0.92 * j + jit(), 0.92 * k + jit()}, rng.uniform(0.85, 1.0),
                   {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)},
                   {rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)}));
      }
  s.particles.physical_state = true;
  Simulation sim(s);
  for (int round = 0; round < 5; ++round) {
    sim.run_steps(5);
    const Particles& p = sim.particles();
    Vec3 f_sum = Vec3::Zero(), m_sum = Vec3::Zero();
    double f_scale = 0, m_scale = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      f_sum += p.f[i];
      f_scale += p.f[i].norm();
      const Vec3 m = p.x[i].cross(p.f[i]) + p.t[i];
      m_sum += m;
      m_scale += m.norm();
    }
    ASSERT_GT(sim.contact_count(), 200);
    EXPECT_LT(f_sum.norm(), 1e-13 * f_scale) << "sum of forces " << f_sum.transpose();
    EXPECT_LT(m_sum.norm(), 1e-12 * m_scale) << "sum of moments " << m_sum.transpose();
  }
}

// A settled column in a closed hopper: the walls carry the whole weight within 0.5%, as
// series.csv reports it (wall_force_z, the force the particles exert on all walls).
TEST(SettledColumn, WallsCarryTheWholeWeightInSeriesCsv) {
  const TempDir temp("hopper_column", TempDir::IfTestFailed);
  const std::string dir = temp.path().string();
  nlohmann::json j = {
      {"name", "column"},
      {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 2.0}, {"height", 40.0}}},
      {"particles", {{"fill", {{"count", 300}, {"initial_speed", 0.2}}}}},
      {"stages", {{{"name", "settle"}, {"until", {{"kinetic_energy_below", 1e-7}}},
                   {"max_duration", 200}}}},
      {"output", {{"snapshot_interval", 0}, {"series_interval", 1.0}}}};
  const LoadedScene scene = parse_scene(j, "");
  RunOptions opt;
  opt.out_dir = dir;
  opt.threads = 2;
  const RunStatus st = run_scene(scene, opt);
  ASSERT_EQ(st.state, RunState::Finished);
  ASSERT_LT(st.time, 200.0) << "did not settle";

  const SeriesCsv series = read_series_csv(dir + "/series.csv");
  const std::string header = series.header_line();
  ASSERT_EQ(header.rfind("time,stage,particles,discharged,kinetic_energy,wall_force_x,"
                         "wall_force_y,wall_force_z", 0),
            0u);
  const std::vector<std::string>* last = nullptr;  // the last line that is not empty
  for (const auto& row : series.rows)
    if (!row.empty()) last = &row;
  const std::vector<double> cols = last ? numbers(*last) : std::vector<double>{};
  ASSERT_GE(cols.size(), 8u);
  // The weight of what is in the hopper: 300 spheres of mass d^3 (density 6/pi).
  Simulation sim(scene.scene, 1);
  double weight = 0;
  for (double m : sim.particles().mass) weight += m;
  EXPECT_EQ(cols[3], 0.0);  // nothing discharged through the plug
  EXPECT_NEAR(cols[7], -weight, 0.005 * weight);
  EXPECT_LT(std::hypot(cols[5], cols[6]), 0.005 * weight);
}

}  // namespace
}  // namespace hopper::test
