// The pair contacts of one thread, evaluated in batches of SIMD lanes.
//
// The pair loop (Simulation::pair_kernel) works in three phases per batch:
//   1. select  (scalar) walk the neighbour rows, skip the entries that do not touch and copy the
//              inputs of those that do into this structure of arrays;
//   2. evaluate (vector) the contact law (sim/contact/contact_law.hpp, the same text the wall
//              loops use) on kLanes contacts at a time (sim/contact/lanes.hpp);
//   3. scatter (scalar) write each result to its slot and history and sum it into its row in
//              the order of the row.
// Phase 2 is where the time goes (six square roots and three divisions per contact), and lanes
// do it kLanes at a time. Every contact goes through the same vector code: the last batch is
// padded to a whole number of lanes (with copies of its last contact, whose results are not
// used), so a contact's result does not depend on where a thread's batch boundaries fall, and
// the state stays the same to the bit for any number of threads.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sim/contact/contact_geometry.hpp"
#include "sim/contact/contact_law.hpp"
#include "sim/contact/contact_params.hpp"

namespace hopper {

struct alignas(64) PairBatch {
  // Contacts per batch, a whole number of lanes: the ~30 arrays below stay within the 32 KiB
  // of an L1 data cache.
  static constexpr int kCapacity = 64;
  static_assert(kCapacity % kLanes == 0);

  // Inputs (phase 1). d = x_i - x_j, d2 = |d|^2, dv = v_i - v_j, and the history's slots (its
  // parts as the sub-models declare them, sim/contact/history.hpp), updated in place.
  static constexpr int kSlots = ContactHistory::kSlots;
  alignas(64) double dx[kCapacity], dy[kCapacity], dz[kCapacity], d2[kCapacity];
  alignas(64) double ri[kCapacity], rj[kCapacity], mi[kCapacity], mj[kCapacity];
  alignas(64) double dvx[kCapacity], dvy[kCapacity], dvz[kCapacity];
  alignas(64) double wix[kCapacity], wiy[kCapacity], wiz[kCapacity];
  alignas(64) double wjx[kCapacity], wjy[kCapacity], wjz[kCapacity];
  alignas(64) double hist[kSlots][kCapacity];
  // Outputs (phase 2): force on i, torques on i and j.
  alignas(64) double fx[kCapacity], fy[kCapacity], fz[kCapacity];
  alignas(64) double tix[kCapacity], tiy[kCapacity], tiz[kCapacity];
  alignas(64) double tjx[kCapacity], tjy[kCapacity], tjz[kCapacity];
  // 0 for a contact past the overlap limit or with coincident centres: not evaluated, reported.
  alignas(64) double ok[kCapacity];
  // Where each contact came from: its row (particle i) and neighbour-list entry.
  std::uint32_t row[kCapacity], entry[kCapacity];
  int count = 0;

  bool full() const { return count == kCapacity; }

  // Pads the batch to whole lanes with copies of its last contact.
  int padded() {
    const int n = (count + kLanes - 1) / kLanes * kLanes;
    if (count == 0) return 0;
    const int last = count - 1;
    double* in[] = {dx, dy, dz, d2, ri, rj, mi, mj, dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz};
    for (double* a : in) std::fill(a + count, a + n, a[last]);
    for (double* a : hist) std::fill(a + count, a + n, a[last]);
    return n;
  }

  // Phase 2: the contact law on every contact of the batch, kLanes at a time.
  template <class Fx>
  void evaluate(const ContactParams& params, double dt) {
    const int n = padded();
    for (int l = 0; l < n; l += kLanes) {
      const auto at = [l](const double* a) { return LaneDouble(a + l, stdx::vector_aligned); };
      const LaneDouble r_i = at(ri), r_j = at(rj), sum = r_i + r_j;
      const LaneDouble dist = lane::sqrt(at(d2));
      LaneDouble slots[kSlots];
      for (int k = 0; k < kSlots; ++k) slots[k] = at(hist[k]);
      BasicContactHistory<LaneVec3> h;
      h.from_slots(slots);
      // The part of an initial overlap still being released is not a sign of trouble.
      const LaneMask good =
          (sum - dist - h.delta_ref <= kOverlapLimit * lane::min(r_i, r_j)) && (dist > 1e-9 * sum);
      lane::select(good, LaneDouble(1.0), LaneDouble(0.0)).copy_to(ok + l, stdx::vector_aligned);
      const LaneVec3 nrm = LaneVec3::load(dx + l, dy + l, dz + l) * LaneDouble(1.0 / dist);
      const BasicContactGeometry<LaneVec3> g = pair_contact_geometry(
          nrm, dist, r_i, r_j, at(mi), at(mj), LaneVec3::load(dvx + l, dvy + l, dvz + l),
          LaneVec3::load(wix + l, wiy + l, wiz + l), LaneVec3::load(wjx + l, wjy + l, wjz + l));
      const BasicContactForce<LaneVec3> c = contact_force<Fx>(params, g, h, dt);
      h.to_slots(slots);
      for (int k = 0; k < kSlots; ++k) slots[k].copy_to(hist[k] + l, stdx::vector_aligned);
      c.force.store(fx + l, fy + l, fz + l);
      c.torque_i.store(tix + l, tiy + l, tiz + l);
      c.torque_j.store(tjx + l, tjy + l, tjz + l);
    }
  }
};

}  // namespace hopper
