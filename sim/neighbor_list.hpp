// Neighbour search: a cell grid plus a Verlet list with a skin.
//
// Every rebuild (1) drops particles below the removal height, (2) sorts the particles by cell
// for memory locality, (3) lists each pair (i, j), i < j in storage order, whose gap is below
// the skin, (4) carries each pair's contact history over from the previous list by id pair, and
// (5) builds the transpose, so that forces can be gathered per particle in a fixed order. The
// list stays valid until some particle has moved more than half the skin: two particles then
// approach by at most one skin, so no contact is ever missed, whatever the size range (the
// cell size is the largest diameter plus the skin).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/contact/contact_law.hpp"
#include "sim/particles.hpp"

namespace hopper {

struct NeighborList {
  double skin = 0.1;  // [d]

  // Half list in CSR form: the entries of particle i are [start[i], start[i+1]); j > i.
  std::vector<std::uint32_t> start;
  std::vector<std::uint32_t> j;
  std::vector<ContactHistory> history;  // aligned with j
  std::vector<std::uint8_t> touching;   // aligned with j: in contact this step

  // Transpose: the entries k whose j[k] is particle p are in_entry[in_start[p] .. in_start[p+1]),
  // and entry k sits at position in_pos[k] of it.
  std::vector<std::uint32_t> in_start;
  std::vector<std::uint32_t> in_entry;
  std::vector<std::uint32_t> in_pos;
  // This step's result of each entry, stored in transpose order so that the gather reads each
  // particle's slots contiguously: the force on i (j gets its negative) and the torque on j.
  // Zero when not touching. The rest of a contact's result (normal force, torque on i) follows
  // from these and the geometry (Simulation::contacts).
  struct Slot {
    Vec3 force;
    Vec3 torque_j;
  };
  std::vector<Slot> slot;

  std::vector<Vec3> x_ref;  // positions at the last rebuild
  std::int64_t builds = 0;

  // The previous build, kept for carrying histories over (double buffer: the next build swaps
  // it back, so no rebuild allocates once sizes have settled), and scratch arrays.
  struct Previous {
    std::vector<std::uint32_t> start, j;
    std::vector<ContactHistory> history;
    std::vector<std::uint8_t> touching;
  } prev;
  struct Scratch {
    std::vector<std::int64_t> old_index;
    std::vector<std::uint32_t> kept, cell_of, cell_start, fill;
  } scratch;

  std::size_t entries() const { return j.size(); }
};

struct RebuildResult {
  std::vector<std::uint32_t> order;  // new storage index k came from old index order[k]
  std::int64_t removed = 0;          // particles dropped below removal_z
};

// The transpose (in_start, in_entry, in_pos) of list.j for n particles, as a rebuild makes it.
void build_transpose(NeighborList& list, std::size_t n);

// Rebuilds `list` for `p`, reordering `p` (the caller permutes its own per-particle arrays with
// the returned order). threads: OpenMP threads for the pair search.
RebuildResult rebuild_neighbor_list(Particles& p, NeighborList& list, double removal_z,
                                    int threads);

}  // namespace hopper
