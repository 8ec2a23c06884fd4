#include "analysis/contact_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "sim/simulation.hpp"
#include "sim/sources.hpp"

namespace hopper {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A scene of exactly these particles (continued as they are, no overlap release), the
// material's elastic constants and density, and nothing dissipative but `c_n`.
Scene bare_scene(const MaterialDef& material, double time_step, double c_n) {
  Scene s;
  s.name = "accuracy-check";
  s.time_step = time_step;
  s.gravity = {0, 0, 0};
  s.material.density = material.density;
  s.material.youngs_modulus = material.youngs_modulus;
  s.material.poisson_ratio = material.poisson_ratio;
  s.material.friction = 0;
  s.material.rolling_friction = 0;
  s.material.normal_damping = c_n;
  s.material.tangential_damping = 0;
  s.particles.kind = SourceKind::List;
  s.particles.physical_state = true;
  s.effects.friction = false;
  s.effects.tangential_damping = false;
  s.effects.rolling_friction = false;
  s.effects.normal_damping = c_n > 0;
  s.effects.gravity = false;
  s.effects.walls = false;
  return s;
}

std::size_t index_of(const Simulation& sim, std::int64_t id) {
  const auto& ids = sim.particles().id;
  return static_cast<std::size_t>(std::find(ids.begin(), ids.end(), id) - ids.begin());
}

struct PairRun {
  double contact_time = kNaN;  // interpolated end of contact (started at t = 0)
  double speed_after = kNaN;   // relative normal speed after separation
};

// The two spheres from touching to apart; throws NumericalFailure.
PairRun run_pair(const Scene& scene, double radius, double max_time) {
  Simulation sim(scene, 1);
  const auto overlap = [&] {
    const Particles& p = sim.particles();
    const std::size_t a = index_of(sim, 0), b = index_of(sim, 1);
    return 2.0 * radius - (p.x[b] - p.x[a]).norm();
  };
  PairRun r;
  double prev = overlap(), prev_t = sim.time();
  bool inside = false;
  while (sim.time() < max_time) {
    sim.step();
    const double now = overlap();
    if (now > 0) inside = true;
    if (inside && now <= 0) {
      r.contact_time = prev_t + (sim.time() - prev_t) * prev / (prev - now);
      break;
    }
    prev = now;
    prev_t = sim.time();
  }
  if (!std::isfinite(r.contact_time)) return r;
  const Particles& p = sim.particles();
  const std::size_t a = index_of(sim, 0), b = index_of(sim, 1);
  r.speed_after = (p.v[b] - p.v[a]).x();  // positive: moving apart
  return r;
}

}  // namespace

double effective_modulus(const MaterialDef& m) {
  return m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
}

double hertz_contact_time(double e_star, double r_star, double m_star, double v) {
  return 2.868 * std::pow(m_star * m_star / (r_star * e_star * e_star * v), 0.2);
}

double restitution_of_damping(double c_n) {
  if (c_n <= 0) return 1.0;
  const double beta = -c_n / std::sqrt(5.0 / 6.0);
  if (beta <= -1.0) return kNaN;
  return std::exp(beta * M_PI / std::sqrt(1.0 - beta * beta));
}

ImpactCheck head_on_impact(const MaterialDef& material, bool normal_damping, double time_step,
                           double diameter, double speed) {
  ImpactCheck c;
  c.diameter = diameter;
  c.speed = speed;
  c.time_step = time_step;
  const double r = diameter / 2;
  const double m = material.density * M_PI / 6.0 * diameter * diameter * diameter;
  c.contact_time_closed_form = hertz_contact_time(effective_modulus(material), r / 2, m / 2, speed);
  const double c_n = normal_damping ? material.normal_damping : 0.0;
  c.restitution_closed_form = restitution_of_damping(c_n);
  const auto place = [&](Scene& s) {
    ParticleInit a, b;
    a.diameter = b.diameter = diameter;
    a.position = {0, 0, 0};
    b.position = {diameter, 0, 0};  // touching: overlap exactly 0 at t = 0
    a.velocity = {0.5 * speed, 0, 0};
    b.velocity = {-0.5 * speed, 0, 0};
    s.particles.list = {a, b};
  };
  const double max_time = 100 * c.contact_time_closed_form;
  try {
    Scene elastic = bare_scene(material, time_step, 0.0);
    place(elastic);
    const PairRun e = run_pair(elastic, r, max_time);
    Scene damped = bare_scene(material, time_step, c_n);
    place(damped);
    const PairRun d = c_n > 0 ? run_pair(damped, r, max_time) : e;
    if (!std::isfinite(e.contact_time) || !std::isfinite(d.contact_time)) {
      c.error = "the spheres did not separate within 100 contact times";
      return c;
    }
    c.contact_time = e.contact_time;
    c.restitution = d.speed_after / speed;
    c.ok = std::isfinite(c.restitution);
    if (!c.ok) c.error = "non-finite rebound speed";
  } catch (const NumericalFailure& ex) {
    c.error = ex.what();
  }
  return c;
}

EnergyDriftCheck elastic_box_energy_drift(const MaterialDef& material, double time_step,
                                          double duration, double speed) {
  EnergyDriftCheck c;
  c.duration = duration;
  Scene s = bare_scene(material, time_step, 0.0);
  constexpr double kSide = 5.0;
  s.effects.walls = true;
  const auto plane = [](Vec3Array point, Vec3Array normal) {
    WallDef w;
    w.type = WallType::Plane;
    w.point = point;
    w.normal = normal;
    w.friction = 0;
    return w;
  };
  s.walls = {plane({0, 0, 0}, {1, 0, 0}), plane({kSide, 0, 0}, {-1, 0, 0}),
             plane({0, 0, 0}, {0, 1, 0}), plane({0, kSide, 0}, {0, -1, 0}),
             plane({0, 0, 0}, {0, 0, 1}), plane({0, 0, kSide}, {0, 0, -1})};
  Random rng(20261213);
  const double spacing = kSide / 3;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) {
        ParticleInit p;
        p.diameter = 1.0;
        p.position = {(i + 0.5) * spacing, (j + 0.5) * spacing, (k + 0.5) * spacing};
        // A random direction (uniform in the cube, normalised) and a random magnitude.
        Vec3 v;
        do {
          v = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
        } while (v.norm() < 0.1 || v.norm() > 1.0);
        v *= speed * rng.uniform(0.5, 1.0) / v.norm();
        p.velocity = {v.x(), v.y(), v.z()};
        s.particles.list.push_back(p);
      }
  try {
    Simulation sim(s, 1);
    c.initial = sim.energies().total();
    const auto steps = static_cast<std::int64_t>(std::llround(duration / time_step));
    for (std::int64_t n = 0; n < steps; ++n) {
      sim.step();
      c.max_deviation =
          std::max(c.max_deviation, std::abs(sim.energies().total() - c.initial) / c.initial);
    }
    c.steps = steps;
    c.drift = (sim.energies().total() - c.initial) / c.initial;
    c.ok = std::isfinite(c.drift);
    if (!c.ok) c.error = "non-finite energy";
  } catch (const NumericalFailure& ex) {
    c.error = ex.what();
  }
  return c;
}

}  // namespace hopper
