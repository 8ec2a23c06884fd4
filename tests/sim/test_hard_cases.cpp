// Degenerate and adversarial inputs (PHYSICS.md, "Degenerate cases that must not produce NaN or
// a kick", and the peers' traps): vanishing overlaps, directionless springs and spins, the
// hopper axis, the orifice rim, inserted overlaps, coincident centres, grazing impacts, a far
// too large time step through the binary, and the energy budget of a long closed-box run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "sim/contact/contact_law.hpp"
#include "sim/sources.hpp"
#include "tests/support/process.hpp"
#include "tests/support/scenes.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

bool finite(const Vec3& v) { return v.allFinite(); }

// ---- 1, 2: the contact law called directly ---------------------------------------------------

template <int I>
ContactForce law(const ContactParams& p, const ContactGeometry& g, ContactHistory& h, double dt) {
  return contact_force<FxOf<I>>(p, g, h, dt);
}

// Calls every instantiation of the law (kEffectSets) with a copy of `h0`.
template <class Check, int... I>
void for_each_instantiation(std::integer_sequence<int, I...>, const ContactParams& p,
                            const ContactGeometry& g, const ContactHistory& h0, double dt,
                            Check&& check) {
  (
      [&] {
        ContactHistory h = h0;
        const ContactForce f = law<I>(p, g, h, dt);
        check(I, f, h);
      }(),
      ...);
}

ContactGeometry unit_pair_geometry(double delta, const Vec3& n) {
  ContactGeometry g;
  g.n = n;
  g.delta = delta;
  g.r_star = 0.25;
  g.m_star = 0.5;
  g.arm_i = 0.5 - 0.5 * delta;
  g.arm_j = 0.5 - 0.5 * delta;
  g.v_rel = Vec3::Zero();
  g.w_rel = Vec3::Zero();
  return g;
}

ContactParams paper_params() {
  MaterialDef m;  // the paper's: mu 0.6, c_n = c_t = 0.3, mu_r 0.001
  // Every normal model's constants, so that each instantiation has its own (a linear stiffness
  // for hooke, at its default).
  m.normal_stiffness = HookeNormal::default_stiffness(m);
  return make_contact_params(m, m.friction);
}

TEST(HardCasesContactLaw, OverlapGoingToZeroGivesFiniteOutputsAndABoundedSpring) {
  const ContactParams p = paper_params();
  const double dt = 1e-3;
  const Vec3 n = Vec3(1, 2, 3).normalized();
  const Vec3 t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  const std::vector<double> deltas = {
      1e-300, 1e-200, 1e-100, 1e-30, 1e-12, 0.0, std::numeric_limits<double>::denorm_min()};
  struct Spring {
    const char* what;
    Vec3 xi;
    double delta_ref;
  };
  const std::vector<Spring> springs = {
      {"large spring", 1e-3 * t1 - 2e-3 * t2, 0.0},
      {"spring off the plane", 1e-3 * t1 + 1e-3 * n, 0.0},
      {"tiny spring", 1e-310 * t2, 0.0},
      {"no spring", Vec3::Zero(), 0.0},
      {"initial overlap being released", 1e-4 * t1, 1e-3},
  };
  for (double delta : deltas) {
    for (const Spring& s : springs) {
      ContactGeometry g = unit_pair_geometry(delta, n);
      g.v_rel = 0.3 * t1 - 0.2 * t2 - 0.1 * n;  // sliding and approaching
      g.w_rel = 1.0 * t1 + 2.0 * t2 + 3.0 * n;  // rolling and twisting
      ContactHistory h0;
      h0.xi = s.xi;
      h0.delta_ref = s.delta_ref;
      for_each_instantiation(
          std::make_integer_sequence<int, kEffectSets>{}, p, g, h0, dt,
          [&](int fx, const ContactForce& f, const ContactHistory& h) {
            SCOPED_TRACE(::testing::Message()
                         << "delta " << delta << ", " << s.what << ", effects index " << fx);
            EXPECT_TRUE(finite(f.force)) << f.force.transpose();
            EXPECT_TRUE(std::isfinite(f.normal)) << f.normal;
            EXPECT_TRUE(finite(f.torque_i)) << f.torque_i.transpose();
            EXPECT_TRUE(finite(f.torque_j)) << f.torque_j.transpose();
            EXPECT_TRUE(finite(h.xi)) << h.xi.transpose();
            EXPECT_TRUE(std::isfinite(h.delta_ref));
            EXPECT_GE(h.delta_ref, 0.0);
            if ((fx & 1) == 0) return;  // no friction: the spring is not part of the law
            // The overlap the law used (after releasing any initial overlap), and its slip
            // distance delta_max of eq. 5. Tolerance: 1e-12 relative, the rounding of the
            // rescale xi *= d_max / |xi|.
            const double used = delta - h.delta_ref;
            const double d_max = p.mu * p.slip_ratio * std::max(0.0, used);
            EXPECT_LE(h.xi.norm(), d_max * (1 + 1e-12))
                << "spring " << h.xi.transpose() << " exceeds delta_max " << d_max;
          });
    }
  }
}

TEST(HardCasesContactLaw, NoTangentialMotionAndNoRollingGiveNoTangentialForceOrTorque) {
  const ContactParams p = paper_params();
  const double dt = 1e-3;
  // n along z first: then every projection is exact and the results must be exactly zero. An
  // oblique n: v_rel = v n leaves a rounding residue of v_t ~ 1e-17, so the tangential force
  // and the rolling torque must stay below 1e-12 of the normal force (times the lever 0.5).
  for (const Vec3& n : {Vec3(0, 0, 1), Vec3(1, -2, 3).normalized()}) {
    const bool exact = n.z() == 1.0;
    for (double v_n : {0.0, -0.2, 0.2}) {
      for (double twist : {0.0, 0.7}) {
        ContactGeometry g = unit_pair_geometry(1e-3, n);
        g.v_rel = v_n * n;
        g.w_rel = twist * n;  // spin about the normal only: no relative rolling
        ContactHistory h0;    // xi = 0
        for_each_instantiation(
            std::make_integer_sequence<int, kEffectSets>{}, p, g, h0, dt,
            [&](int fx, const ContactForce& f, const ContactHistory& h) {
              SCOPED_TRACE(::testing::Message() << "n " << n.transpose() << ", v_n " << v_n
                                                << ", twist " << twist << ", effects " << fx);
              ASSERT_TRUE(finite(f.force) && finite(f.torque_i) && finite(f.torque_j) &&
                          finite(h.xi) && std::isfinite(f.normal));
              EXPECT_GT(std::abs(f.normal), 0.0);
              const Vec3 tangential = f.force - f.force.dot(n) * n;
              const double tol = exact ? 0.0 : 1e-12 * std::abs(f.normal);
              EXPECT_LE(tangential.norm(), tol) << tangential.transpose();
              EXPECT_LE(f.torque_i.norm(), 0.5 * tol) << f.torque_i.transpose();
              EXPECT_LE(f.torque_j.norm(), 0.5 * tol) << f.torque_j.transpose();
              EXPECT_LE(h.xi.norm(), exact ? 0.0 : 1e-15) << h.xi.transpose();
            });
      }
    }
  }
}

// ---- 3, 4: the hopper's axis and its orifice rim ---------------------------------------------

constexpr double kHopperRadius = 5, kOrificeRadius = 2;

// A cylinder of radius 5 about z and a bottom at z = 0 with an orifice of radius 2 (open), the
// paper's full model, gravity on, one sphere of diameter 1.
Scene hopper_with(const ParticleInit& p) {
  Scene s = empty_scene();
  const MaterialDef paper;
  s.material = paper;
  s.gravity = {0, 0, -1};
  all_effects(s);
  WallDef cyl;
  cyl.type = WallType::Cylinder;
  cyl.radius = kHopperRadius;
  cyl.z_min = 0;
  cyl.z_max = 20;
  cyl.friction = 0.5;
  WallDef bottom;
  bottom.type = WallType::Bottom;
  bottom.z = 0;
  bottom.orifice_radius = kOrificeRadius;
  bottom.friction = 0.5;
  s.walls = {cyl, bottom};
  s.particles.list = {p};
  return s;
}

TEST(HardCasesHopper, ParticleOnTheAxisFallsFreelyThroughTheOpenOrifice) {
  const double z0 = 3.0;
  Simulation sim(hopper_with(sphere({0, 0, z0}, 1.0)));
  sim.open_orifice();
  // Velocity Verlet integrates a constant force exactly: z(t) = z0 - t^2 / 2 up to rounding,
  // far below the 1e-9 asked for, until it passes removal_z = -5 at t = 4 and is discharged.
  const std::int64_t steps = 5000;
  for (std::int64_t k = 0; k < steps && sim.particles().size() == 1; ++k) {
    sim.step();
    const Particles& p = sim.particles();
    if (p.size() == 0) break;
    const double t = sim.time();
    ASSERT_TRUE(finite(p.x[0]) && finite(p.v[0]) && finite(p.w[0])) << "step " << k;
    ASSERT_TRUE(sim.contacts().empty()) << "a contact at t = " << t << ", z = " << p.x[0].z();
    EXPECT_EQ(sim.wall_force(), Vec3::Zero());
    ASSERT_NEAR(p.x[0].z(), z0 - 0.5 * t * t, 1e-9) << "t = " << t;
    ASSERT_EQ(p.x[0].x(), 0.0);
    ASSERT_EQ(p.x[0].y(), 0.0);
    ASSERT_NEAR(p.v[0].z(), -t, 1e-9);
    ASSERT_EQ(p.w[0], Vec3::Zero());
  }
  EXPECT_NEAR(sim.time(), 4.0, 2 * sim.dt()) << "removed when it passed removal_z = -5";
  EXPECT_EQ(sim.discharged(), 1);
}

// The unit normal of a contact record, from its centre and contact point.
Vec3 record_normal(const Simulation& sim, const ContactRecord& c) {
  const Vec3 x = sim.particles().x[0];
  return (x - c.point).normalized();
}

// The rim point nearest a centre over the hole, or the plate's foot point below a centre on it.
Vec3 rim_point(const Vec3& x) {
  const double rho = std::hypot(x.x(), x.y());
  if (rho >= kOrificeRadius) return Vec3(x.x(), x.y(), 0.0);
  return Vec3(kOrificeRadius * x.x() / rho, kOrificeRadius * x.y() / rho, 0.0);
}

TEST(HardCasesHopper, SphereDroppedOnTheRimEdgeBouncesWithoutGainingEnergy) {
  for (double phi : {0.0, 1.0, 2.5}) {
    SCOPED_TRACE(::testing::Message() << "azimuth " << phi);
    const double z0 = 1.0;  // falls 0.5 onto the rim: impact speed 1
    Scene s = hopper_with(
        sphere({kOrificeRadius * std::cos(phi), kOrificeRadius * std::sin(phi), z0}, 1.0));
    s.material.normal_damping = 0.3;
    Simulation sim(s);
    sim.open_orifice();
    const double e_before = sim.energies().total();
    bool touched = false, released = false;
    double worst_rise_after = -std::numeric_limits<double>::infinity();
    double v_up = 0;
    for (int k = 0; k < 3000 && !(released && sim.particles().x[0].z() > 0.55); ++k) {
      sim.step();
      ASSERT_EQ(sim.particles().size(), 1u);
      const Particles& p = sim.particles();
      ASSERT_TRUE(finite(p.x[0]) && finite(p.v[0]) && finite(p.w[0])) << "step " << k;
      const std::vector<ContactRecord> cs = sim.contacts();
      for (const ContactRecord& c : cs) {
        ASSERT_EQ(c.j, -1);
        ASSERT_EQ(c.wall, 1) << "only the bottom may be touched";
        ASSERT_TRUE(finite(c.force) && finite(c.normal_force) && finite(c.torque_i));
        // From the rim point to the centre; 1e-9: the rounding of rebuilding it from the
        // contact point.
        const Vec3 expected = (p.x[0] - rim_point(p.x[0])).normalized();
        const Vec3 n = record_normal(sim, c);
        EXPECT_LT((n - expected).norm(), 1e-9) << n.transpose() << " vs " << expected.transpose();
      }
      if (!cs.empty()) touched = true;
      if (touched && cs.empty()) {
        released = true;
        v_up = std::max(v_up, p.v[0].z());
        worst_rise_after = std::max(worst_rise_after, sim.energies().total() - e_before);
      }
    }
    ASSERT_TRUE(touched);
    ASSERT_TRUE(released) << "it never left the rim";
    EXPECT_GT(v_up, 0.0) << "it should bounce";
    // Energy never created: at most 1e-6 of the energy before (here m g z0 = 1).
    EXPECT_LE(worst_rise_after, 1e-6 * std::abs(e_before)) << "energy before " << e_before;
    std::cout << "[ measured ] rim edge at azimuth " << phi << ": rebound speed " << v_up
              << ", energy after minus before " << worst_rise_after << "\n";
  }
}

TEST(HardCasesHopper, SphereJustInsideTheRimIsDeflectedTowardsTheAxis) {
  const double r = 0.5;
  const double rho0 = kOrificeRadius - 0.3 * r;
  for (double phi : {0.0, 2.0}) {
    SCOPED_TRACE(::testing::Message() << "azimuth " << phi);
    const Vec3 radial(std::cos(phi), std::sin(phi), 0.0);
    Scene s = hopper_with(sphere({rho0 * radial.x(), rho0 * radial.y(), 1.0}, 2 * r));
    s.material.normal_damping = 0.3;
    Simulation sim(s);
    sim.open_orifice();
    bool touched = false, released = false;
    for (int k = 0; k < 3000 && !released; ++k) {
      sim.step();
      ASSERT_EQ(sim.particles().size(), 1u);
      const Particles& p = sim.particles();
      ASSERT_TRUE(finite(p.x[0]) && finite(p.v[0]) && finite(p.w[0])) << "step " << k;
      const std::vector<ContactRecord> cs = sim.contacts();
      for (const ContactRecord& c : cs) {
        ASSERT_EQ(c.wall, 1);
        const Vec3 rim = kOrificeRadius * radial;
        const Vec3 expected = (p.x[0] - rim).normalized();
        EXPECT_LT((record_normal(sim, c) - expected).norm(), 1e-9);
        EXPECT_LT(expected.dot(radial), 0.0) << "the rim edge pushes towards the axis";
      }
      if (!cs.empty()) touched = true;
      if (touched && cs.empty()) released = true;
    }
    ASSERT_TRUE(touched) << "it should touch the rim edge";
    ASSERT_TRUE(released);
    const Vec3 v = sim.particles().v[0];
    EXPECT_LT(v.dot(radial), 0.0) << "v " << v.transpose() << ": deflected towards the axis";
    // No sideways kick out of the plane through the axis and the centre (rounding only).
    EXPECT_LT(std::abs(v.dot(Vec3(-radial.y(), radial.x(), 0))), 1e-12);
  }
}

// A sphere wider than the orifice would rest on the whole rim circle, a contact the rim-edge
// model (one nearest rim point) does not describe; and nothing could be discharged. Such a
// scene is refused up front, naming the orifice and the particle size.
TEST(HardCasesHopper, AnOrificeNarrowerThanTheLargestParticleIsRefused) {
  for (double r0 : {0.3, 0.45}) {
    Scene s = hopper_with(sphere({0, 0, 1}, 1.0));
    s.walls[1].orifice_radius = r0;
    try {
      Simulation sim(s);
      ADD_FAILURE() << "orifice radius " << r0 << " accepted";
    } catch (const SourceError& e) {
      EXPECT_NE(std::string(e.what()).find("narrower than the largest particle"),
                std::string::npos)
          << e.what();
    }
  }
  Scene ok = hopper_with(sphere({0, 0, 1}, 1.0));
  ok.walls[1].orifice_radius = 0.5;  // exactly the particle's radius: allowed
  EXPECT_NO_THROW(Simulation sim(ok));
}

// ---- 5: an overlap inserted from a file ------------------------------------------------------

TEST(HardCasesOverlap, InsertedOverlapIsReleasedGently) {
  Scene s = empty_scene();
  const MaterialDef paper;
  s.material = paper;  // default damping, friction and rolling
  all_effects(s);
  s.particles.physical_state = false;  // geometry from a file: the overlap is released
  const double gap = 1.0 - 1.0 / 6.0;  // overlap a third of a radius
  s.particles.list = {sphere({0, 0, 0}, 1.0), sphere({gap, 0, 0}, 1.0)};
  Simulation sim(s);
  const double limit = 0.3;  // [sqrt(g d)], 3 x kOverlapReleaseSpeed
  static_assert(kOverlapReleaseSpeed < 0.3);
  double fastest = 0;
  const auto steps = static_cast<std::int64_t>(std::llround(5.0 / sim.dt()));
  for (std::int64_t k = 0; k < steps; ++k) {
    sim.step();
    const Particles& p = sim.particles();
    for (std::size_t i = 0; i < p.size(); ++i) {
      ASSERT_TRUE(finite(p.v[i]) && finite(p.x[i]));
      fastest = std::max(fastest, p.v[i].norm());
    }
  }
  const Particles& p = sim.particles();
  const double dist = (p.x[0] - p.x[1]).norm();
  const double rel = (p.v[0] - p.v[1]).norm();
  std::cout << "[ measured ] inserted overlap: fastest particle " << fastest
            << ", relative speed at t = 5: " << rel << ", gap " << dist - 1.0 << "\n";
  EXPECT_GT(dist, 1.0) << "still touching after 5 time units";
  EXPECT_TRUE(sim.contacts().empty());
  EXPECT_LT(rel, limit);
  EXPECT_LT(fastest, limit);
}

// ---- 6: coincident centres -------------------------------------------------------------------

TEST(HardCasesCoincident, SceneParserRefusesTwoParticlesAtTheSamePlace) {
  const nlohmann::json j = nlohmann::json::parse(R"({
    "particles": {"list": [{"position": [1, 2, 3], "diameter": 1},
                           {"position": [1, 2, 3], "diameter": 0.9}]},
    "stages": [{"duration": 1}]
  })");
  try {
    parse_scene(j, "");
    FAIL() << "parse_scene accepted two particles at the same centre";
  } catch (const SceneError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("particles.list"), std::string::npos) << what;
    EXPECT_TRUE(std::regex_search(what, std::regex(R"(\b0\b)"))) << what;
    EXPECT_TRUE(std::regex_search(what, std::regex(R"(\b1\b)"))) << what;
  }
}

TEST(HardCasesCoincident, EngineFailsWithAMessageOnCoincidentCentres) {
  for (bool physical : {true, false}) {
    SCOPED_TRACE(physical ? "physical state" : "geometry from a file");
    Scene s = empty_scene();
    s.particles.physical_state = physical;
    s.particles.list = {sphere({1, 2, 3}, 1.0), sphere({1, 2, 3}, 1.0), sphere({5, 5, 5}, 1.0)};
    std::string message;
    try {
      Simulation sim(s);
      sim.step();
      FAIL() << "no failure on coincident centres; particle 0 at "
             << sim.particles().x[0].transpose();
    } catch (const NumericalFailure& e) {
      message = e.what();
    }
    EXPECT_NE(message.find("coincident"), std::string::npos) << message;
    EXPECT_NE(message.find("particle 0"), std::string::npos) << message;
    EXPECT_NE(message.find("particle 1"), std::string::npos) << message;
  }
}

// ---- A state that is not a number, particles flown apart: numerical failures, not discharges

// A particle whose position is NaN (a corrupted state) fails the simulation, naming it, and is
// not counted as discharged (it would fail the removal test z >= removal_z).
TEST(HardCasesNotANumber, NaNPositionIsANumericalFailureNotADischarge) {
  Scene s = empty_scene();
  s.particles.list = {sphere({1, 2, 3}, 1.0), sphere({5, 5, 5}, 1.0), sphere({9, 5, 5}, 1.0)};
  Simulation sim(s, 1);
  SimulationState state = sim.state();
  const std::int64_t before = state.discharged;
  for (std::size_t k = 0; k < state.id.size(); ++k) {
    if (state.id[k] == 1) state.x[k].z() = std::numeric_limits<double>::quiet_NaN();
  }
  Simulation bad(s, state, 1);
  std::string message;
  try {
    for (int i = 0; i < 10; ++i) bad.step();
    FAIL() << "ten steps with a NaN position and no failure";
  } catch (const NumericalFailure& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("particle 1"), std::string::npos) << message;
  EXPECT_NE(message.find("nan"), std::string::npos) << message;
  EXPECT_EQ(bad.discharged(), before);
}

// Particles spread over more cells than the neighbour grid can hold: a numerical failure with a
// message (it was a plain runtime_error, which a run reported as an internal fault).
TEST(HardCasesNotANumber, ParticlesFlownApartAreANumericalFailure) {
  Scene s = empty_scene();
  s.particles.list = {sphere({0, 0, 0}, 1.0), sphere({1e7, 1e7, 0}, 1.0),
                      sphere({0, 1e7, 1e7}, 1.0)};
  try {
    Simulation sim(s, 1);
    sim.step();
    FAIL() << "particles 1e7 d apart in three directions built a neighbour grid";
  } catch (const NumericalFailure& e) {
    EXPECT_NE(std::string(e.what()).find("blown up"), std::string::npos) << e.what();
  }
}

// ---- 7: grazing oblique impacts (LAMMPS PR 5007) ---------------------------------------------

// A sphere of diameter 1 at speed 1 hits the plane z = 0 at `deg` degrees from its normal, with
// friction 0.5 and damping c_n = c_t = c, dt = 1e-4. Returns the kinetic energy before and
// after, and the after split into the normal part m v_z^2 / 2 and the rest (tangential and
// rotational).
struct Impact {
  double before = 0, after = 0, normal_before = 0, normal_after = 0;
};

Impact grazing_impact(int deg, double c) {
  const double r = 0.5, speed = 1.0;
  const double th = deg * M_PI / 180.0;
  Scene s = empty_scene();
  s.material.friction = 0.5;
  s.material.normal_damping = c;
  s.material.tangential_damping = c;
  all_effects(s);
  s.time_step = 1e-4;
  s.walls = {plane_wall({0, 0, 0}, {0, 0, 1}, 0.5)};
  s.particles.list = {
      sphere({0, 0, r + 1e-9}, 2 * r, {speed * std::sin(th), 0, -speed * std::cos(th)})};
  Simulation sim(s);
  Impact im;
  im.before = sim.energies().kinetic();
  im.normal_before = 0.5 * std::pow(sim.particles().v[0].z(), 2);
  bool touched = false, done = false;
  for (int k = 0; k < 200000 && !done; ++k) {
    sim.step();
    const bool touching = sim.contact_count() > 0;
    touched = touched || touching;
    done = touched && !touching;
  }
  EXPECT_TRUE(done) << "the contact did not end";
  const Particles& p = sim.particles();
  EXPECT_TRUE(finite(p.v[0]) && finite(p.w[0]));
  im.after = sim.energies().kinetic();
  im.normal_after = 0.5 * p.mass[0] * p.v[0].z() * p.v[0].z();
  return im;
}

TEST(HardCasesGrazing, ObliqueImpactOnAPlaneNeverCreatesKineticEnergy) {
  double worst_total = -1, worst_tangential = -1, worst_normal = -1;
  int worst_angle = -1;
  for (double c : {0.0, 0.3}) {
    for (int deg = 0; deg <= 89; ++deg) {
      SCOPED_TRACE(::testing::Message() << "c_n = c_t = " << c << ", angle " << deg);
      const Impact im = grazing_impact(deg, c);
      const double tangential_before = im.before - im.normal_before;
      const double tangential_after = im.after - im.normal_after;
      // The trap itself: friction and its spring history never give back more than they took.
      // Tolerance 1e-9 of the impact's kinetic energy (measured: at most 0, i.e. rounding).
      EXPECT_LE(tangential_after, tangential_before + 1e-9 * im.before)
          << "tangential + rotational kinetic energy " << tangential_before << " -> "
          << tangential_after;
      // The whole kinetic energy: at most 1e-9 more after than before. The one case without any
      // dissipation (c = 0 and a head-on impact: no tangential motion, so no friction) is left
      // with the velocity Verlet error of an elastic Hertz contact alone, of order dt^2 and of
      // either sign: measured +1.69e-7 at dt = 1e-4 (3.5e-8 at 5e-5, 8.0e-9 at 2.5e-5). There the
      // bound is 1e-6, the integrator's, not the trap's.
      const bool elastic_head_on = c == 0.0 && deg == 0;
      const double tol = elastic_head_on ? 1e-6 : 1e-9;
      EXPECT_LE(im.after, im.before * (1 + tol))
          << "kinetic energy " << im.before << " -> " << im.after;
      if (c == 0.0) {
        // Elastic normal motion: its energy is given back up to the integration error
        // (measured at most 2.5e-7 of the impact energy over all angles).
        EXPECT_NEAR(im.normal_after, im.normal_before, 1e-6 * im.before);
        worst_normal = std::max(worst_normal, (im.normal_after - im.normal_before) / im.before);
      }
      const double rise = (im.after - im.before) / im.before;
      if (!elastic_head_on && rise > worst_total) worst_total = rise, worst_angle = deg;
      worst_tangential =
          std::max(worst_tangential, (tangential_after - tangential_before) / im.before);
    }
  }
  std::cout << "[ measured ] grazing impacts: largest relative change of kinetic energy "
            << worst_total << " (at " << worst_angle << " degrees, head-on elastic left out), "
            << "of the tangential + rotational part " << worst_tangential
            << ", of the elastic normal part " << worst_normal << "\n";
}

// ---- 8: a far too large time step through the binary -----------------------------------------

class HardCasesBinary : public ::testing::Test {
 protected:
  const TempDir temp_{"hopper_hard_cases", TempDir::IfTestFailed};
  const fs::path dir_ = temp_.path();
};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

TEST_F(HardCasesBinary, FarTooLargeTimeStepFailsCleanlyWithAdvice) {
  const fs::path scene = dir_ / "scene.json";
  std::ofstream(scene) << R"({
    "name": "too-large-step",
    "time_step": 0.05,
    "hopper": {"diameter": 6, "orifice_diameter": 2, "height": 40},
    "particles": {"fill": {"count": 200, "initial_speed": 1}},
    "stages": [{"name": "fill", "duration": 10}, {"name": "out", "open_orifice": true, "duration": 10}],
    "output": {"snapshot_interval": 0.05, "contacts": true, "series_interval": 0.05}
  })";
  const fs::path out = dir_ / "run";
  const Process p =
      run_hopper({"run", scene.string(), "--out", out.string(), "--threads", "1"}, dir_);
  EXPECT_EQ(p.signal, 0);
  ASSERT_EQ(p.exit_code, 3) << "stderr:\n" << p.err;
  EXPECT_NE(p.err.find("particle"), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("time"), std::string::npos) << p.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(p.err, m, std::regex(R"(time_step <= ([0-9.eE+-]+))"))) << p.err;
  const double advised = std::stod(m[1].str());
  EXPECT_GT(advised, 0.0);
  EXPECT_LT(advised, 0.05);

  const RunStatus st = read_status(out.string());
  EXPECT_EQ(st.state, RunState::Failed);
  EXPECT_FALSE(st.error.empty());
  EXPECT_NE(st.error.find("time_step <="), std::string::npos) << st.error;

  for (const char* file : {"series.csv", "status.json"}) {
    const std::string text = lower(slurp(out / file));
    ASSERT_FALSE(text.empty()) << file;
    EXPECT_EQ(text.find("nan"), std::string::npos) << file << ":\n" << text;
    EXPECT_EQ(text.find("inf"), std::string::npos) << file << ":\n" << text;
  }

  const std::string h5 = (out / "snapshots.h5").string();
  const std::vector<SnapshotInfo> infos = list_snapshots(h5);
  ASSERT_FALSE(infos.empty());
  for (const SnapshotInfo& info : infos) {
    const Snapshot s = read_snapshot(h5, info.key);
    EXPECT_TRUE(std::isfinite(s.time) && std::isfinite(s.discharge_time)) << info.key;
    bool ok = true;
    for (std::size_t k = 0; k < s.id.size(); ++k) {
      ok = ok && std::isfinite(s.radius[k]) && finite(s.position[k]) && finite(s.velocity[k]) &&
           finite(s.angular_velocity[k]);
    }
    for (const ContactRecord& c : s.contacts) {
      ok = ok && finite(c.force) && finite(c.normal_force) && finite(c.torque_i) &&
           finite(c.torque_j) && finite(c.point);
    }
    EXPECT_TRUE(ok) << "non-finite value in snapshot " << info.key;
  }
}

// ---- 9: a closed box, long run ---------------------------------------------------------------

// 150 spheres of diameter 0.8-1 at random non-overlapping places in the box [0, 6]^3 bounded by
// six planes, with random velocities of at most 1.
Scene closed_box(const MaterialDef& m, double wall_friction) {
  Scene s = empty_scene();
  s.material = m;
  s.gravity = {0, 0, -1};
  all_effects(s);
  const double L = 6;
  s.walls = {plane_wall({0, 0, 0}, {1, 0, 0}, wall_friction),
             plane_wall({L, 0, 0}, {-1, 0, 0}, wall_friction),
             plane_wall({0, 0, 0}, {0, 1, 0}, wall_friction),
             plane_wall({0, L, 0}, {0, -1, 0}, wall_friction),
             plane_wall({0, 0, 0}, {0, 0, 1}, wall_friction),
             plane_wall({0, 0, L}, {0, 0, -1}, wall_friction)};
  Random rng(2024);
  std::vector<ParticleInit>& list = s.particles.list;
  while (list.size() < 150) {
    const double d = rng.uniform(0.8, 1.0), r = d / 2;
    const Vec3Array x{rng.uniform(r + 0.01, L - r - 0.01), rng.uniform(r + 0.01, L - r - 0.01),
                      rng.uniform(r + 0.01, L - r - 0.01)};
    bool free = true;
    for (const ParticleInit& q : list) {
      const double dx = x[0] - q.position[0], dy = x[1] - q.position[1], dz = x[2] - q.position[2];
      const double sum = r + q.diameter / 2 + 0.01;
      if (dx * dx + dy * dy + dz * dz < sum * sum) free = false;
    }
    if (!free) continue;
    Vec3 v(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    if (v.norm() > 1) continue;
    list.push_back(sphere(x, d, {v.x(), v.y(), v.z()}));
  }
  return s;
}

struct EnergyTrace {
  double initial = 0;  // total at t = 0
  double scale = 0;    // kinetic + potential at t = 0 (the energy scale of the run)
  double rise = 0;     // largest excess over the running minimum
  double drift = 0;    // largest |E - E0|
  double final_total = 0;
};

EnergyTrace run_box(const Scene& s, double duration) {
  Simulation sim(s);
  const Energies e0 = sim.energies();
  EnergyTrace t;
  t.initial = e0.total();
  t.scale = e0.kinetic() + e0.potential;
  double running_min = t.initial;
  const auto steps = static_cast<std::int64_t>(std::llround(duration / sim.dt()));
  for (std::int64_t k = 1; k <= steps; ++k) {
    sim.step();
    if (k % 10 != 0) continue;
    const double e = sim.energies().total();
    if (!std::isfinite(e)) {
      ADD_FAILURE() << "non-finite energy at step " << k;
      return t;
    }
    t.rise = std::max(t.rise, e - running_min);
    t.drift = std::max(t.drift, std::abs(e - t.initial));
    running_min = std::min(running_min, e);
  }
  t.final_total = sim.energies().total();
  return t;
}

TEST(HardCasesClosedBox, FullModelNeverGainsEnergyOverTwentyTimeUnits) {
  MaterialDef m;  // the paper's: friction 0.6, c_n = c_t = 0.3, rolling 0.001
  const Scene s = closed_box(m, 0.5);
  const EnergyTrace t = run_box(s, 20.0);
  std::cout << "[ measured ] closed box, full model: initial total " << t.initial
            << ", energy scale " << t.scale << ", largest rise over the running minimum " << t.rise
            << " (" << t.rise / t.initial << " of the initial total), final " << t.final_total
            << "\n";
  // Tolerance from measurements (dt 1e-3, sampled every 10 steps; the run is chaotic, so any
  // change in rounding gives another sample): this packing (seed 2024) never rose above its
  // running minimum (0; every step 2.8e-13, rounding); five other packings (seeds 7, 99, 5, 11,
  // 12) rose by at most 2.2e-5 = 6.5e-8 of their initial total (then 8.3e-6, 7.8e-7, 2.4e-7,
  // 0): single contacts whose damping does not outweigh the integration error of their Hertz
  // spring. 3x the largest: 2e-7 of the initial total (about 7e-5), far below the cap of 1e-3
  // of the kinetic + potential energy scale (0.35).
  const double tol = std::min(2e-7 * t.initial, 1e-3 * t.scale);
  EXPECT_LE(t.rise, tol);
  EXPECT_LT(t.final_total, t.initial) << "the full model dissipates";
}

TEST(HardCasesClosedBox, WithoutDissipationTotalEnergyIsConserved) {
  MaterialDef m;
  m.friction = 0;
  m.normal_damping = 0;
  m.tangential_damping = 0;
  m.rolling_friction = 0;
  const Scene s = closed_box(m, 0.0);
  const EnergyTrace t = run_box(s, 20.0);
  std::cout << "[ measured ] closed box, no dissipation: initial total " << t.initial
            << ", largest |E - E0| " << t.drift << " (" << t.drift / t.initial
            << " relative), final " << t.final_total << "\n";
  // Velocity Verlet: the energy error of each Hertz collision is of order dt^2 and of either
  // sign, so the total wanders. Measured (dt 1e-3, sampled every 10 steps), largest |E - E0|
  // over E0: 5.4e-5 for this packing (3.4e-5 before a change in the order of the force sums:
  // the run is chaotic), 4.0e-5 .. 6.8e-5 for seeds 7, 99, 5, 11, 12; at dt 5e-4 it fell to
  // 1.2e-5 .. 1.6e-5. Tolerance 2e-4 of E0: 3x the largest measured.
  const double tol = 2e-4 * t.initial;
  EXPECT_LE(t.drift, tol);
}

}  // namespace
}  // namespace hopper::test
