// What a time step and a material cost in accuracy, measured on two small simulations whose
// exact answers are known (PHYSICS.md, "Closed forms for validation"):
//
// - a head-on impact of two equal spheres at relative speed v, against
//   the Hertz contact time  t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5), exact for c_n = 0, and
//   the restitution of the damped Hertz contact: c_n = -sqrt(5/6) beta with
//   beta = ln e / sqrt(ln^2 e + pi^2), i.e. ln e = beta pi / sqrt(1 - beta^2) (c_n = 0.3:
//   e = 0.3352, at every speed; eq. 4 unclamped, as the paper and LIGGGHTS);
// - the energy drift of a closed box of elastic, frictionless spheres without gravity: the
//   total energy (kinetic + elastic) is conserved exactly, so its relative change over a
//   fixed time is the integration error alone.
//
// Both run the project's own Simulation with the material and time step given, so they show
// what the step pipeline (velocity Verlet, sim/simulation.hpp) makes of them.
#pragma once

#include <string>

#include "scene/scene.hpp"

namespace hopper {

// E* = E / (2 (1 - nu^2)) of two spheres of the material [stress].
double effective_modulus(const MaterialDef& m);
// The Hertz contact time of a head-on elastic impact [sqrt(d/g)]: E* [stress], R* [d],
// m* [m], v the relative normal speed [sqrt(g d)].
double hertz_contact_time(double e_star, double r_star, double m_star, double v);
// The restitution of eq. 4 with damping ratio c_n >= 0 (LIGGGHTS's law): 1 for c_n = 0; NaN
// from c_n >= sqrt(5/6) on, where the relation has no solution.
double restitution_of_damping(double c_n);

struct ImpactCheck {
  bool ok = false;  // false: the impact failed numerically (error says how)
  std::string error;
  double diameter = 1, speed = 1;  // of each sphere [d]; the relative speed [sqrt(g d)]
  double time_step = 0;            // [sqrt(d/g)]
  // With c_n = 0: from touching (overlap 0 at t = 0) to the overlap's return through 0,
  // interpolated linearly between the two steps about it [sqrt(d/g)].
  double contact_time = 0;
  double contact_time_closed_form = 0;
  // With the material's c_n (0 when normal_damping is off): relative normal speed after over
  // before.
  double restitution = 0;
  double restitution_closed_form = 0;
};

// Two spheres of `diameter` and the material's density, touching at t = 0 and approaching at
// relative speed `speed` along x; no gravity, walls, friction or rolling friction (a head-on
// impact has no tangential motion). Runs at most 100 closed-form contact times.
ImpactCheck head_on_impact(const MaterialDef& material, bool normal_damping, double time_step,
                           double diameter = 1.0, double speed = 1.0);

struct EnergyDriftCheck {
  bool ok = false;
  std::string error;
  double duration = 0;  // simulated [sqrt(d/g)]
  double initial = 0;   // total energy at t = 0 [m g d]
  // (E(duration) - E(0)) / E(0) and the largest |E(t) - E(0)| / E(0) over the steps.
  double drift = 0;
  double max_deviation = 0;
  std::int64_t steps = 0;
};

// 27 spheres of diameter 1 on a 3 x 3 x 3 lattice in a closed cube of side 5 (six plane walls),
// random velocities of magnitude up to `speed` (fixed seed); the material's E, nu and density,
// no friction, damping, rolling friction or gravity. Runs `duration` time units at time_step.
EnergyDriftCheck elastic_box_energy_drift(const MaterialDef& material, double time_step,
                                          double duration = 20.0, double speed = 1.0);

}  // namespace hopper
