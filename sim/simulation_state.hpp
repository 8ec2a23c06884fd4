// Everything a Simulation holds that is not derived from its scene: what a checkpoint stores so
// that a run continued from it is the same to the bit as a run never interrupted (for any
// thread count). The storage order of the particles, the neighbour list with its histories and
// the positions it was built at, each wall's candidate list, the forces of the last evaluation
// (the next half kick uses them) and the bookkeeping of removal and the energy check are all
// state: a list rebuilt at another moment would sum the forces in another order.
#pragma once

#include <cstdint>
#include <vector>

#include "sim/contact/contact_law.hpp"
#include "sim/vec.hpp"

namespace hopper {

struct SimulationState {
  double time = 0;  // [sqrt(d/g)]
  std::int64_t steps = 0;
  std::int64_t discharged = 0;
  bool orifice_open = false;
  double opened_at = 0;  // [sqrt(d/g)]
  bool need_rebuild = false;
  double r_min = 0, r_max = 0;  // of the particles the run started with [d]
  double energy_floor = 0, energy_tolerance = 0, removed_energy = 0;  // [m g d]
  std::int64_t next_energy_check = 0;

  // Particles in storage order.
  std::vector<std::int64_t> id;
  std::vector<Vec3> x, v, w, f, t;  // f, t: the last force evaluation's
  std::vector<double> radius;

  // The neighbour list (the transpose follows from j).
  double skin = 0;
  std::int64_t builds = 0;
  std::vector<std::uint32_t> start, j;
  std::vector<ContactHistory> history;
  std::vector<std::uint8_t> touching;
  std::vector<Vec3> x_ref;

  // Per particle and wall (index i * walls + w), and per wall its candidates.
  std::vector<ContactHistory> wall_history;
  std::vector<ContactForce> wall_force;
  std::vector<std::uint8_t> wall_touching;
  std::vector<std::vector<std::uint32_t>> wall_near;
};

}  // namespace hopper
