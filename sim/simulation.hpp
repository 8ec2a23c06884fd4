// One DEM simulation: the particles, the walls, the neighbour list and the time integration.
//
// The step pipeline (ARCHITECTURE.md):
//   1. half kick   v += dt/2 (f/m + g),  w += dt/2 t/I
//   2. drift       x += dt v             (and the largest displacement since the last rebuild)
//   3. rebuild     when a particle moved more than skin/2 or fell below removal_z
//   4. forces      pairs (contact law per neighbour entry, written to its own slot), then per
//                  particle: walls, and the gather of its pair slots in a fixed order
//   5. half kick   as 1, and the checks for blow-up
// This is velocity Verlet: second order and time-reversible for the conservative part of the
// model, one force evaluation per step, as LIGGGHTS's nve/sphere; the damping and the spring
// increment xi += v_t dt use the half-step velocity. Spheres need no orientation.
//
// Every loop writes only what its iteration owns and sums in a fixed order, so the state after
// N steps is the same to the bit for any number of threads.
#pragma once

#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/contact/contact_params.hpp"
#include "sim/effects.hpp"
#include "sim/neighbor_list.hpp"
#include "sim/pair_batch.hpp"
#include "sim/particles.hpp"
#include "scene/failure.hpp"
#include "scene/scene.hpp"
#include "sim/numerical_failure.hpp"
#include "sim/simulation_state.hpp"
#include "sim/snapshot.hpp"
#include "sim/walls/wall.hpp"

namespace hopper {

struct Energies {
  double translational = 0;  // sum m v^2 / 2 [m g d]
  double rotational = 0;     // sum I w^2 / 2
  double potential = 0;      // sum -m g . x (zero at the origin)
  double elastic = 0;        // contact springs: Hertz normal + tangential
  double kinetic() const { return translational + rotational; }
  double total() const { return kinetic() + potential + elastic; }
};

class Simulation {
 public:
  // Takes the particles from the scene's source (a fill is inserted here, from `seed`).
  explicit Simulation(const Scene& scene, int threads = 1);
  // Continues `state` (from state() of a simulation of the same scene): the next step is the
  // one that simulation would have taken, to the bit. The scene's particle source is not read.
  Simulation(const Scene& scene, const SimulationState& state, int threads);
  // What a checkpoint stores (sim/simulation_state.hpp).
  SimulationState state() const;

  void step();
  void run_steps(std::int64_t n) {
    for (std::int64_t k = 0; k < n; ++k) step();
  }

  double time() const { return time_; }
  std::int64_t step_count() const { return steps_; }
  double dt() const { return dt_; }
  void set_time_step(double dt) { dt_ = dt; }
  int threads() const { return threads_; }
  void set_threads(int t) { threads_ = t < 1 ? 1 : t; }

  bool orifice_open() const { return orifice_open_; }
  void open_orifice();
  double orifice_opened_at() const { return opened_at_; }
  double discharge_time() const { return orifice_open_ ? time_ - opened_at_ : time_; }

  const Particles& particles() const { return p_; }
  Particles& mutable_particles() { return p_; }  // for tests that set up states by hand
  std::int64_t discharged() const { return discharged_; }
  const std::vector<Wall>& walls() const { return walls_; }
  const Effects& pair_effects() const { return pair_fx_; }
  const Effects& wall_effects(std::size_t w) const { return wall_fx_[w]; }
  const NeighborList& neighbor_list() const { return list_; }

  // Total force the particles exert on the walls, from the last force evaluation [m g].
  Vec3 wall_force() const;
  // Per wall.
  std::vector<Vec3> wall_forces() const;
  Energies energies() const;
  double kinetic_energy_per_particle() const;
  std::int64_t contact_count() const;
  // Every touching contact, pairs then walls, with forces and torques of the last evaluation.
  std::vector<ContactRecord> contacts() const;
  Snapshot snapshot(bool with_contacts) const;
  // FNV-1a hash of the whole state (ids, positions, velocities, spins, histories), for the
  // determinism tests.
  std::uint64_t state_hash() const;

  // The largest time step advised for this material and size range, by the normal model's rule
  // (Hertz: 0.1 x the Rayleigh time of the smallest particle, PHYSICS.md).
  double safe_time_step() const;
  const char* time_step_rule() const;  // that rule, in words

  // Re-evaluates forces without moving anything (after editing particles by hand in tests).
  void refresh();
  // One force evaluation at the current positions, as a step does it (contact springs advance
  // by v_t dt): for timing the contact loops alone.
  void evaluate_forces() { compute_forces(); }

 private:
  void set_up_walls(const Scene& scene);  // the walls, their parameters and effects
  void rebuild();
  void compute_forces();
  void check_health();
  void check_energy();
  void append_advice(std::ostringstream& msg) const;
  void mark_initial_overlaps();
  [[gnu::always_inline]] ContactGeometry pair_geometry(std::size_t i, std::size_t j, const Vec3& n, double dist) const;

  // Visit every touching contact with its geometry, for outputs: fn(i, j, entry, geometry)
  // and fn(i, wall, slot, geometry).
  template <class Fn>
  void for_each_pair_contact(Fn&& fn) const;
  template <class Fn>
  void for_each_wall_contact(Fn&& fn) const;

  template <class Fx>
  void pair_kernel();
  template <class Fx>
  void wall_kernel(std::size_t w);
  void gather();

  MaterialDef material_;
  ContactParams pair_params_;
  std::vector<ContactParams> wall_params_;
  Effects pair_fx_;
  std::vector<Effects> wall_fx_;
  bool gravity_on_ = true;
  Vec3 g_{0, 0, -1};
  double dt_ = 0.001;
  double removal_z_ = -5;
  int threads_ = 1;

  Particles p_;
  NeighborList list_;
  std::vector<Wall> walls_;
  // Per particle and wall (index i * walls + w): history and last force.
  std::vector<ContactHistory> wall_hist_;
  std::vector<ContactForce> wall_force_;
  std::vector<std::uint8_t> wall_touch_;
  // Per wall: the particles near enough to touch it before the next list build.
  std::vector<std::vector<std::uint32_t>> wall_near_;
  // Scratch for rebuild(): the wall arrays in the new order, and the near flags.
  std::vector<ContactHistory> wall_scratch_hist_;
  std::vector<ContactForce> wall_scratch_force_;
  std::vector<std::uint8_t> wall_scratch_touch_;
  // Per thread: the pair contacts being evaluated (sim/pair_batch.hpp).
  std::vector<PairBatch> batches_;

  double time_ = 0;
  std::int64_t steps_ = 0;
  std::int64_t discharged_ = 0;
  bool orifice_open_ = false;
  double opened_at_ = 0;
  bool need_rebuild_ = true;
  double r_min_ = 0, r_max_ = 0;

  // Energy-growth detection: the lowest total energy seen (counting what left the system).
  double energy_floor_ = 0;
  double energy_tolerance_ = 0;
  double removed_energy_ = 0;
  std::int64_t next_energy_check_ = 1;

  // Blow-up detection, per force evaluation.
  double worst_overlap_ = 0;  // overlap / smaller radius
  std::int64_t worst_i_ = -1, worst_j_ = -1;
};

// The force kernels dispatch on Effects: one function pointer per instantiation, chosen at
// construction. See sim/force_kernels.cpp.

}  // namespace hopper
