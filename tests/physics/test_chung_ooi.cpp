// Validation of the contact law against closed forms: Chung & Ooi (2011) tests 1-7 as
// PHYSICS.md states them, with the tolerances the issue asks for.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/scenes.hpp"

namespace hopper::test {
namespace {

std::size_t index_of(const Simulation& sim, std::int64_t id) {
  const auto& ids = sim.particles().id;
  for (std::size_t k = 0; k < ids.size(); ++k)
    if (ids[k] == id) return k;
  ADD_FAILURE() << "no particle " << id;
  return 0;
}

struct ImpactRecord {
  double peak_overlap = 0, peak_force = 0, contact_time = 0;
  Vec3 v0_after, v1_after, w0_after, w1_after;
  double ke_before = 0, ke_after = 0;
};

// Steps until the contact has come and gone; records the peak overlap and normal force.
ImpactRecord run_impact(Simulation& sim, double max_time) {
  ImpactRecord r;
  r.ke_before = sim.energies().kinetic();
  bool touched = false;
  std::int64_t touching_steps = 0;
  const auto steps = static_cast<std::int64_t>(max_time / sim.dt());
  for (std::int64_t s = 0; s < steps; ++s) {
    sim.step();
    const auto contacts = sim.contacts();
    if (!contacts.empty()) {
      touched = true;
      ++touching_steps;
      const auto& c = contacts.front();
      r.peak_force = std::max(r.peak_force, c.normal_force.norm());
      const Particles& p = sim.particles();
      const std::size_t i = index_of(sim, c.i);
      double delta;
      if (c.j >= 0) {
        const std::size_t j = index_of(sim, c.j);
        delta = p.radius[i] + p.radius[j] - (p.x[i] - p.x[j]).norm();
      } else {
        delta = 2.0 * (p.radius[i] - (p.x[i] - c.point).norm());
      }
      r.peak_overlap = std::max(r.peak_overlap, delta);
    } else if (touched) {
      break;
    }
  }
  EXPECT_TRUE(touched);
  r.contact_time = static_cast<double>(touching_steps) * sim.dt();
  const Particles& p = sim.particles();
  const std::size_t a = index_of(sim, 0);
  r.v0_after = p.v[a];
  r.w0_after = p.w[a];
  if (p.size() > 1) {
    const std::size_t b = index_of(sim, 1);
    r.v1_after = p.v[b];
    r.w1_after = p.w[b];
  }
  r.ke_after = sim.energies().kinetic();
  return r;
}

// Tests 1 and 2: elastic normal impact, pair and sphere on a plane, at two speeds.
class ElasticNormalImpact : public ::testing::TestWithParam<std::tuple<bool, double>> {};

TEST_P(ElasticNormalImpact, PeakOverlapForceAndContactTimeWithinOnePercent) {
  const auto [on_plane, v] = GetParam();
  Scene s = empty_scene();
  const double d = 1.0, r = 0.5;
  double r_star, m_star;
  if (on_plane) {
    s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, 0.0)};
    s.particles.list = {sphere({0, 0, r + 1e-7}, d, {0, 0, -v})};
    r_star = r;
    m_star = 1.0;
  } else {
    s.particles.list = {sphere({-r - 1e-7, 0, 0}, d, {v / 2, 0, 0}),
                        sphere({r + 1e-7, 0, 0}, d, {-v / 2, 0, 0})};
    r_star = r / 2;
    m_star = 0.5;
  }
  const HertzImpact h = hertz_impact(e_star_of(s.material), r_star, m_star, v);
  s.time_step = h.contact_time / 4000.0;
  Simulation sim(s);
  const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
  EXPECT_NEAR(rec.peak_overlap, h.delta_max, 0.01 * h.delta_max);
  EXPECT_NEAR(rec.peak_force, h.force_max, 0.01 * h.force_max);
  EXPECT_NEAR(rec.contact_time, h.contact_time, 0.01 * h.contact_time);
  // Energy: m* v^2 / 2 = (2/5) P a at the peak, and all of it given back.
  EXPECT_NEAR(0.4 * rec.peak_force * rec.peak_overlap, 0.5 * m_star * v * v,
              0.02 * 0.5 * m_star * v * v);
  EXPECT_NEAR(rec.ke_after, rec.ke_before, 1e-3 * rec.ke_before);
}

INSTANTIATE_TEST_SUITE_P(PairAndPlane, ElasticNormalImpact,
                         ::testing::Combine(::testing::Bool(), ::testing::Values(0.1, 1.0)));

TEST(ElasticNormalImpact, PaperNumbersForUnitSpheres) {
  // PHYSICS.md: two d = 1 spheres, v = 1: t_c = 0.04809, delta_max = 0.01634; v = 0.1: 0.07622,
  // 0.00259. Checks the closed forms used above against the notes.
  const MaterialDef m;
  const HertzImpact a = hertz_impact(e_star_of(m), 0.25, 0.5, 1.0);
  const HertzImpact b = hertz_impact(e_star_of(m), 0.25, 0.5, 0.1);
  EXPECT_NEAR(a.contact_time, 0.04809, 5e-5);
  EXPECT_NEAR(a.delta_max, 0.01634, 5e-5);
  EXPECT_NEAR(b.contact_time, 0.07622, 5e-5);
  EXPECT_NEAR(b.delta_max, 0.00259, 5e-5);
}

// Test 3: restitution set by c_n, independent of the impact speed.
double restitution(double c_n, double v, bool on_plane, double d0 = 1.0, double d1 = 1.0) {
  Scene s = empty_scene();
  s.material.normal_damping = c_n;
  all_effects(s);
  double r_star, m_star;
  const double m0 = d0 * d0 * d0, m1 = d1 * d1 * d1;
  if (on_plane) {
    s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, 0.0)};
    s.particles.list = {sphere({0, 0, d0 / 2 + 1e-9}, d0, {0, 0, -v})};
    r_star = d0 / 2;
    m_star = m0;
  } else {
    s.particles.list = {sphere({-d0 / 2 - 1e-9, 0, 0}, d0, {v * m1 / (m0 + m1), 0, 0}),
                        sphere({d1 / 2 + 1e-9, 0, 0}, d1, {-v * m0 / (m0 + m1), 0, 0})};
    r_star = d0 * d1 / (2 * (d0 + d1));
    m_star = m0 * m1 / (m0 + m1);
  }
  const HertzImpact h = hertz_impact(e_star_of(s.material), r_star, m_star, v);
  s.time_step = h.contact_time / 4000.0;
  Simulation sim(s);
  const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
  if (on_plane) return rec.v0_after.z() / v;
  return (rec.v1_after.x() - rec.v0_after.x()) / v;
}

TEST(Restitution, PaperDampingGives0_3352AtEverySpeed) {
  for (double v : {0.01, 0.1, 1.0, 3.0}) {
    EXPECT_NEAR(restitution(0.3, v, false), 0.3352, 0.0015) << "pair, v = " << v;
    EXPECT_NEAR(restitution(0.3, v, true), 0.3352, 0.0015) << "plane, v = " << v;
  }
}

TEST(Restitution, IndependentOfSpeedAndSizeForSeveralDampings) {
  for (double c_n : {0.05, 0.1, 0.2, 0.5}) {
    const double e_ref = restitution(c_n, 1.0, false);
    EXPECT_GT(e_ref, 0.0);
    EXPECT_LT(e_ref, 1.0);
    for (double v : {0.01, 0.3, 3.0}) {
      EXPECT_NEAR(restitution(c_n, v, false), e_ref, 0.005 * e_ref) << "c_n " << c_n << " v " << v;
      EXPECT_NEAR(restitution(c_n, v, true), e_ref, 0.005 * e_ref) << "c_n " << c_n << " v " << v;
    }
    EXPECT_NEAR(restitution(c_n, 1.0, false, 0.8, 1.0), e_ref, 0.005 * e_ref) << "unequal sizes";
  }
}

// Test 4: oblique impact on a plane in gross sliding (e = 1: c_n = 0).
TEST(ObliqueImpact, SphereOnPlaneInGrossSliding) {
  const double mu = 0.3, v_n = 0.2, r = 0.5;
  for (double ratio : {3.0, 6.0, 20.0}) {  // v_t / v_n above (7/2) mu (1 + e) = 2.1
    const double v_t = ratio * v_n;
    Scene s = empty_scene();
    s.material.friction = mu;
    all_effects(s);
    s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, mu)};
    s.particles.list = {sphere({0, 0, r + 1e-9}, 2 * r, {v_t, 0, -v_n})};
    const HertzImpact h = hertz_impact(e_star_of(s.material), r, 1.0, v_n);
    s.time_step = h.contact_time / 4000.0;
    Simulation sim(s);
    const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
    const double e = 1.0;
    EXPECT_NEAR(rec.v0_after.z(), e * v_n, 0.02 * v_n);
    const double vt_expected = v_t - mu * (1 + e) * v_n;
    EXPECT_NEAR(rec.v0_after.x(), vt_expected, 0.02 * vt_expected) << "v_t/v_n " << ratio;
    const double w_expected = 2.5 * mu * (1 + e) * v_n / r;
    EXPECT_NEAR(rec.w0_after.y(), w_expected, 0.02 * w_expected) << "v_t/v_n " << ratio;
  }
}

// Test 5: oblique impact of two equal spheres in gross sliding. The relative velocities follow
// the plane's law with the pair's relative speeds; each sphere's spin changes by
// (5/4) mu (1 + e) v_n / R (half the normal impulse's lever over I = (2/5) m R^2 with m* = m/2).
TEST(ObliqueImpact, TwoEqualSpheresInGrossSliding) {
  // Slow enough that the spheres slide past each other by well under 1% of R during the
  // contact: the closed form assumes the normal does not turn.
  const double mu = 0.3, v_n = 0.002, r = 0.5;
  const double v_t = 8.0 * v_n;  // > (7/2) mu (1 + e) v_n
  Scene s = empty_scene();
  s.material.friction = mu;
  all_effects(s);
  // i below, j above along z; relative velocity of i w.r.t. j: (v_t, 0, +v_n) towards j.
  s.particles.list = {sphere({0, 0, -r - 1e-9}, 2 * r, {v_t / 2, 0, v_n / 2}),
                      sphere({0, 0, r + 1e-9}, 2 * r, {-v_t / 2, 0, -v_n / 2})};
  const HertzImpact h = hertz_impact(e_star_of(s.material), r / 2, 0.5, v_n);
  s.time_step = h.contact_time / 4000.0;
  Simulation sim(s);
  const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
  const double e = 1.0;
  const Vec3 rel = rec.v0_after - rec.v1_after;
  EXPECT_NEAR(-rel.z(), e * v_n, 0.02 * v_n);
  const double vt_expected = v_t - mu * (1 + e) * v_n;
  EXPECT_NEAR(rel.x(), vt_expected, 0.02 * vt_expected);
  const double dw = 1.25 * mu * (1 + e) * v_n / r;
  // i (below) is dragged backwards at its top: spin about -y; j the mirror image.
  EXPECT_NEAR(rec.w0_after.y(), -dw, 0.02 * dw);
  EXPECT_NEAR(rec.w1_after.y(), -dw, 0.02 * dw);
}

// Test 6: a spinning sphere dropped on a wall, slipping throughout.
TEST(SpinningImpact, SphereSpinningAgainstAWall) {
  const double mu = 0.3, v = 0.2, r = 0.5;
  const double w0 = 10.0;  // contact speed w0 r = 5 >> (7/2) mu (1+e) v
  Scene s = empty_scene();
  s.material.friction = mu;
  all_effects(s);
  s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, mu)};
  s.particles.list = {sphere({0, 0, r + 1e-9}, 2 * r, {0, 0, -v}, {0, w0, 0})};
  const HertzImpact h = hertz_impact(e_star_of(s.material), r, 1.0, v);
  s.time_step = h.contact_time / 4000.0;
  Simulation sim(s);
  const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
  const double e = 1.0;
  EXPECT_NEAR(rec.v0_after.z(), e * v, 0.02 * v);
  const double vx = mu * (1 + e) * v;
  EXPECT_NEAR(rec.v0_after.x(), vx, 0.02 * vx);
  const double w_expected = w0 - 2.5 * mu * (1 + e) * v / r;
  EXPECT_NEAR(rec.w0_after.y(), w_expected, 0.02 * (w0 - w_expected));
}

// Test 7: counter-spinning spheres head-on, with no relative tangential velocity at the
// contact: no tangential force, spins and the normal rebound kept.
TEST(SpinningImpact, CounterSpinningSpheresKeepTheirSpins) {
  const double mu = 0.3, v = 0.2, r = 0.5, w = 3.0;
  Scene s = empty_scene();
  s.material.friction = mu;
  all_effects(s);
  s.particles.list = {sphere({-r - 1e-9, 0, 0}, 2 * r, {v / 2, 0, 0}, {0, w, 0}),
                      sphere({r + 1e-9, 0, 0}, 2 * r, {-v / 2, 0, 0}, {0, -w, 0})};
  const HertzImpact h = hertz_impact(e_star_of(s.material), r / 2, 0.5, v);
  s.time_step = h.contact_time / 4000.0;
  Simulation sim(s);
  const ImpactRecord rec = run_impact(sim, 3.0 * h.contact_time);
  EXPECT_NEAR(rec.w0_after.y(), w, 1e-9 * w);
  EXPECT_NEAR(rec.w1_after.y(), -w, 1e-9 * w);
  EXPECT_NEAR(rec.v0_after.x(), -v / 2, 1e-3 * v);
  EXPECT_NEAR(rec.v0_after.z(), 0.0, 1e-12);
}

}  // namespace
}  // namespace hopper::test
