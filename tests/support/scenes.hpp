// Small scenes built in code for the tests: a few particles, chosen walls, chosen effects.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace hopper::test {

// The paper's material (SPEC.md defaults) with nothing dissipative unless asked.
inline Scene empty_scene() {
  Scene s;
  s.name = "test";
  s.gravity = {0, 0, 0};
  s.material.normal_damping = 0;
  s.material.tangential_damping = 0;
  s.material.friction = 0;
  s.material.rolling_friction = 0;
  s.particles.kind = SourceKind::List;
  s.particles.physical_state = true;  // tests place exact states
  StageDef run;
  run.name = "run";
  run.duration = 1.0;
  s.stages = {run};
  return s;
}

inline ParticleInit sphere(Vec3Array x, double d, Vec3Array v = {0, 0, 0},
                           Vec3Array w = {0, 0, 0}) {
  ParticleInit p;
  p.position = x;
  p.diameter = d;
  p.velocity = v;
  p.angular_velocity = w;
  return p;
}

inline WallDef plane_wall(Vec3Array point, Vec3Array normal, double friction) {
  WallDef w;
  w.type = WallType::Plane;
  w.point = point;
  w.normal = normal;
  w.friction = friction;
  return w;
}

// Effects on for whatever the parameters call for (as io/scene_json.cpp resolves them).
inline void all_effects(Scene& s) { s.effects = EffectsDef{}; }

// The Hertz closed forms of PHYSICS.md for a head-on impact at relative speed v.
struct HertzImpact {
  double delta_max, force_max, contact_time;
};
inline HertzImpact hertz_impact(double e_star, double r_star, double m_star, double v) {
  HertzImpact h;
  h.delta_max = std::pow(15.0 * m_star * v * v / (16.0 * e_star * std::sqrt(r_star)), 0.4);
  h.force_max = 4.0 / 3.0 * e_star * std::sqrt(r_star) * std::pow(h.delta_max, 1.5);
  h.contact_time = 2.868 * std::pow(m_star * m_star / (r_star * e_star * e_star * v), 0.2);
  return h;
}

inline double e_star_of(const MaterialDef& m) {
  return m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
}

}  // namespace hopper::test
