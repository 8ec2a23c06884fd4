// The linear spring-dashpot normal model (material.normal_model "hooke",
// sim/contact/hooke_normal.hpp) against its closed forms: with omega_0 = sqrt(k_n / m*) and c_n
// the damping ratio, a head-on impact lasts t_c = pi / (omega_0 sqrt(1 - c_n^2)) and rebounds
// with e = exp(-pi c_n / sqrt(1 - c_n^2)), both independent of the impact speed; undamped, the
// peak overlap is v / omega_0. Pairs and a sphere on a plane (R* = R_i, m* = m_i).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "io/scene_json.hpp"
#include "tests/support/scenes.hpp"

namespace hopper::test {
namespace {

constexpr double kPi = std::numbers::pi;

struct Impact {
  double contact_time = 0, rebound = 0, peak_overlap = 0;
};

// A head-on impact at relative speed v of two unit spheres (m* = 1/2) or of one on a plane
// (m* = 1), with the time step a 2000th of the contact time: the time from the first step in
// contact to the first step out of it, the relative speed after over v, the largest overlap.
Impact linear_impact(double k_n, double c_n, double v, bool on_plane) {
  Scene s = empty_scene();
  s.material.normal_model = NormalModel::Hooke;
  s.material.normal_stiffness = k_n;
  s.material.normal_damping = c_n;
  all_effects(s);
  const double m_star = on_plane ? 1.0 : 0.5;
  const double t_c = kPi / (std::sqrt(k_n / m_star) * std::sqrt(1 - c_n * c_n));
  s.time_step = t_c / 2000.0;
  if (on_plane) {
    s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, 0.0)};
    s.particles.list = {sphere({0, 0, 0.5 + 1e-12}, 1.0, {0, 0, -v})};
  } else {
    s.particles.list = {sphere({-0.5 - 1e-12, 0, 0}, 1.0, {v / 2, 0, 0}),
                        sphere({0.5 + 1e-12, 0, 0}, 1.0, {-v / 2, 0, 0})};
  }
  Simulation sim(s);
  Impact out;
  bool touched = false;
  for (int step = 0; step < 8000; ++step) {
    sim.step();
    const Particles& p = sim.particles();
    const double gap =
        on_plane ? p.x[0].z() - p.radius[0] : (p.x[1] - p.x[0]).norm() - p.radius[0] - p.radius[1];
    if (gap < 0) {
      if (!touched) out.contact_time = -sim.time();
      touched = true;
      out.peak_overlap = std::max(out.peak_overlap, -gap);
    } else if (touched) {
      out.contact_time += sim.time();
      const std::size_t a = p.id[0] == 0 ? 0 : 1;
      out.rebound = on_plane ? p.v[0].z() / v : (p.v[1 - a].x() - p.v[a].x()) / v;
      return out;
    }
  }
  ADD_FAILURE() << "the contact did not end";
  return out;
}

TEST(HookeNormal, ElasticImpactLastsPiOverOmegaAtEverySpeed) {
  const double k_n = 2000;
  for (const bool plane : {false, true}) {
    const double m_star = plane ? 1.0 : 0.5;
    const double omega = std::sqrt(k_n / m_star);
    for (const double v : {0.01, 0.1, 1.0, 3.0}) {
      const Impact i = linear_impact(k_n, 0.0, v, plane);
      // One step of resolution each side: 1e-3 of t_c.
      EXPECT_NEAR(i.contact_time, kPi / omega, 1.5e-3 * kPi / omega) << "plane " << plane << " v " << v;
      EXPECT_NEAR(i.rebound, 1.0, 1e-4) << "plane " << plane << " v " << v;
      EXPECT_NEAR(i.peak_overlap, v / omega, 1e-4 * v / omega) << "plane " << plane << " v " << v;
    }
  }
}

TEST(HookeNormal, RestitutionAndContactTimeFromTheDampingRatio) {
  const double k_n = 2000;
  for (const double c_n : {0.1, 0.3, 0.6}) {
    const double root = std::sqrt(1 - c_n * c_n);
    const double e = std::exp(-kPi * c_n / root);
    for (const bool plane : {false, true}) {
      const double t_c = kPi / (std::sqrt(k_n / (plane ? 1.0 : 0.5)) * root);
      for (const double v : {0.01, 0.3, 3.0}) {
        const Impact i = linear_impact(k_n, c_n, v, plane);
        EXPECT_NEAR(i.rebound, e, 2e-3 * e) << "c_n " << c_n << " plane " << plane << " v " << v;
        EXPECT_NEAR(i.contact_time, t_c, 1.5e-3 * t_c)
            << "c_n " << c_n << " plane " << plane << " v " << v;
      }
    }
  }
  // The paper's damping ratio: 0.372 (Hertz: 0.3352, PHYSICS.md).
  EXPECT_NEAR(std::exp(-kPi * 0.3 / std::sqrt(1 - 0.09)), 0.3723, 1e-4);
}

// The default stiffness: an impact of two unit spheres at sqrt(g d) lasts as long as Hertz's
// (simulated with both laws, within 1 %); 2135 for the paper's material.
TEST(HookeNormal, DefaultStiffnessGivesHertzContactTimeOfAUnitImpact) {
  nlohmann::json j = {{"material", {{"normal_model", "hooke"}}},
                      {"particles", {{"list", {{{"position", {0, 0, 0}}, {"diameter", 1}}}}}},
                      {"stages", {{{"duration", 1}}}}};
  const Scene hooke = parse_scene(j, "").scene;
  EXPECT_NEAR(hooke.material.normal_stiffness, 2135, 1);
  const Impact linear = linear_impact(hooke.material.normal_stiffness, 0.0, 1.0, false);
  const HertzImpact hertz = hertz_impact(e_star_of(MaterialDef{}), 0.25, 0.5, 1.0);
  EXPECT_NEAR(linear.contact_time, hertz.contact_time, 0.01 * hertz.contact_time);

  // normal_stiffness is the linear model's: refused with Hertz's, naming the key.
  j["material"] = {{"normal_stiffness", 100}};
  try {
    parse_scene(j, "");
    ADD_FAILURE() << "normal_stiffness accepted with hertz";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.key_path, "material.normal_stiffness");
  }
}

}  // namespace
}  // namespace hopper::test
