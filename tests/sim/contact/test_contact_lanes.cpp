// The pair loop evaluates the contact law kLanes contacts at a time (sim/pair_batch.hpp,
// sim/contact/lanes.hpp). These tests hold that vector path to the one-contact law that the
// wall loops, the outputs and the hard-case tests use: same forces, torques, springs and
// verdicts in every regime of the law (stuck, partial slip, gross sliding, no displacement,
// vanishing overlap, an initial overlap being released, viscous and capped rolling, past the
// overlap limit, coincident centres), for every effect set (kEffectSets); and a contact's result does
// not depend on where in a batch it sits, which is what keeps runs bitwise identical for any
// thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include "sim/contact/contact_law.hpp"
#include "sim/pair_batch.hpp"

namespace hopper {
namespace {

struct PairInput {
  Vec3 d;  // x_i - x_j
  double ri, rj, mi, mj;
  Vec3 dv, wi, wj;
  ContactHistory h;
};

ContactParams paper_params() {
  MaterialDef m;  // the paper's: E 50000, nu 0.3, mu 0.6, c_n = c_t = 0.3, mu_r 0.001
  // Every normal model's constants, so that each instantiation has its own (a linear stiffness
  // for hooke, at its default).
  m.normal_stiffness = HookeNormal::default_stiffness(m);
  return make_contact_params(m, m.friction);
}

// Contacts of the paper's material in every regime of the law, in a fixed pseudo-random order.
std::vector<PairInput> regime_contacts() {
  const ContactParams p = paper_params();
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0), size(0.4, 0.5);
  const auto unit = [&] {
    Vec3 v(u(rng), u(rng), u(rng));
    return Vec3(v / v.norm());
  };
  std::vector<PairInput> out;
  const double overlaps[] = {1e-12, 1e-6, 1e-4, 2e-3, 0.02, 0.6};     // 0.6 r: past the limit
  const double spring_fraction[] = {0.0, 0.1, 0.7, 0.999, 1.5, 4.0};  // of delta_max
  for (double delta : overlaps) {
    for (double frac : spring_fraction) {
      for (int rep = 0; rep < 3; ++rep) {
        PairInput c;
        c.ri = size(rng);
        c.rj = size(rng);
        c.mi = 2.0 * c.ri * c.ri * c.ri;
        c.mj = 2.0 * c.rj * c.rj * c.rj;
        const Vec3 n = unit();
        c.d = (c.ri + c.rj - delta * std::min(c.ri, c.rj)) * n;
        c.dv = 0.3 * unit();
        c.wi = (rep == 0 ? 0.0 : 2.0) * unit();   // rep 0: no spin (viscous rolling at w_t = 0)
        c.wj = (rep == 2 ? 50.0 : 0.5) * unit();  // rep 2: fast spin (capped rolling)
        const double d_max = p.mu * p.slip_ratio * delta * std::min(c.ri, c.rj);
        const Vec3 t = n.cross(unit()).normalized();
        c.h.xi = frac * d_max * t + (rep == 1 ? 1e-3 : 0.0) * d_max * n;
        // An initial overlap being released: part of the overlap, or more than all of it.
        c.h.delta_ref = rep == 1 ? 0.5 * delta * std::min(c.ri, c.rj)
                                 : (rep == 2 && frac > 1 ? 2.0 * delta : 0.0);
        out.push_back(c);
      }
    }
  }
  PairInput coincident = out.front();
  coincident.d = Vec3::Zero();
  out.push_back(coincident);
  return out;
}

void put(PairBatch& b, int c, const PairInput& in) {
  b.dx[c] = in.d.x(), b.dy[c] = in.d.y(), b.dz[c] = in.d.z(), b.d2[c] = in.d.squaredNorm();
  b.ri[c] = in.ri, b.rj[c] = in.rj, b.mi[c] = in.mi, b.mj[c] = in.mj;
  b.dvx[c] = in.dv.x(), b.dvy[c] = in.dv.y(), b.dvz[c] = in.dv.z();
  b.wix[c] = in.wi.x(), b.wiy[c] = in.wi.y(), b.wiz[c] = in.wi.z();
  b.wjx[c] = in.wj.x(), b.wjy[c] = in.wj.y(), b.wjz[c] = in.wj.z();
  double slots[PairBatch::kSlots];
  in.h.to_slots(slots);
  for (int k = 0; k < PairBatch::kSlots; ++k) b.hist[k][c] = slots[k];
}

struct Result {
  bool ok;
  Vec3 force, torque_i, torque_j, xi;
  double delta_ref;
};

Result from_batch(const PairBatch& b, int c) {
  double slots[PairBatch::kSlots];
  for (int k = 0; k < PairBatch::kSlots; ++k) slots[k] = b.hist[k][c];
  ContactHistory h;
  h.from_slots(slots);
  return {b.ok[c] != 0.0,
          Vec3(b.fx[c], b.fy[c], b.fz[c]),
          Vec3(b.tix[c], b.tiy[c], b.tiz[c]),
          Vec3(b.tjx[c], b.tjy[c], b.tjz[c]),
          h.xi,
          h.delta_ref};
}

// The one-contact law on the same input, as the wall loops call it.
template <int I>
Result one_contact(const ContactParams& p, const PairInput& in, double dt) {
  const double dist = in.d.norm();
  const double sum = in.ri + in.rj;
  Result r{};
  r.ok = sum - dist - in.h.delta_ref <= kOverlapLimit * std::min(in.ri, in.rj) && dist > 1e-9 * sum;
  if (!r.ok) return r;
  const ContactGeometry g = pair_contact_geometry(Vec3(in.d / dist), dist, in.ri, in.rj, in.mi,
                                                  in.mj, in.dv, in.wi, in.wj);
  ContactHistory h = in.h;
  const ContactForce f =
      contact_force<FxOf<I>>(p, g, h, dt);
  r.force = f.force;
  r.torque_i = f.torque_i;
  r.torque_j = f.torque_j;
  r.xi = h.xi;
  r.delta_ref = h.delta_ref;
  return r;
}

// Evaluates `in` in batches of PairBatch::kCapacity, the first `offset` lanes holding copies of
// the first contact, and returns the results of `in` only.
template <int I>
std::vector<Result> batched(const ContactParams& p, const std::vector<PairInput>& in, double dt,
                            int offset) {
  std::vector<PairInput> all(static_cast<std::size_t>(offset), in.front());
  all.insert(all.end(), in.begin(), in.end());
  std::vector<Result> out;
  PairBatch b;
  for (std::size_t first = 0; first < all.size(); first += PairBatch::kCapacity) {
    b.count = 0;
    for (std::size_t k = first; k < all.size() && b.count < PairBatch::kCapacity; ++k) {
      put(b, b.count++, all[k]);
    }
    b.evaluate<FxOf<I>>(p, dt);
    for (int c = 0; c < b.count; ++c) out.push_back(from_batch(b, c));
  }
  out.erase(out.begin(), out.begin() + offset);
  return out;
}

// |a - b| within `rel` of `scale`, per component.
void expect_near(const Vec3& a, const Vec3& b, double scale, double rel, const char* what) {
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), rel * scale)
      << what << ": lanes " << a.transpose() << " vs one contact " << b.transpose();
}

template <int I>
void check_lanes_match_one_contact() {
  const ContactParams p = paper_params();
  const double dt = 1e-3;
  const std::vector<PairInput> in = regime_contacts();
  const std::vector<Result> lanes = batched<I>(p, in, dt, 0);
  ASSERT_EQ(lanes.size(), in.size());
  int evaluated = 0;
  for (std::size_t c = 0; c < in.size(); ++c) {
    SCOPED_TRACE(::testing::Message() << "effects index " << I << ", contact " << c);
    const Result one = one_contact<I>(p, in[c], dt);
    ASSERT_EQ(lanes[c].ok, one.ok);
    if (!one.ok) continue;
    ++evaluated;
    // Tolerance 1e-12 of each quantity's scale: the two paths are the same formulas, and
    // differ only where the compiler fuses a multiply and an add in one and not the other.
    const double f_scale = one.force.norm() + 1e-300;
    const double t_scale = one.torque_i.norm() + one.torque_j.norm() + 1e-300;
    const double xi_scale = one.xi.norm() + in[c].h.xi.norm() + 1e-300;
    expect_near(lanes[c].force, one.force, f_scale, 1e-12, "force");
    expect_near(lanes[c].torque_i, one.torque_i, t_scale, 1e-12, "torque on i");
    expect_near(lanes[c].torque_j, one.torque_j, t_scale, 1e-12, "torque on j");
    expect_near(lanes[c].xi, one.xi, xi_scale, 1e-12, "spring");
    EXPECT_NEAR(lanes[c].delta_ref, one.delta_ref, 1e-15);
    EXPECT_TRUE(lanes[c].force.allFinite() && lanes[c].xi.allFinite());
  }
  // The set covers the law, not only its failures: most contacts are evaluated.
  EXPECT_GT(evaluated, static_cast<int>(in.size()) * 3 / 4);
}

template <int... I>
void check_all(std::integer_sequence<int, I...>) {
  (check_lanes_match_one_contact<I>(), ...);
}

TEST(ContactLanes, TheLaneLawMatchesTheOneContactLawInEveryRegimeForEveryEffectSet) {
  check_all(std::make_integer_sequence<int, kEffectSets>{});
}

TEST(ContactLanes, AContactsResultDoesNotDependOnItsPlaceInTheBatch) {
  const ContactParams p = paper_params();
  const std::vector<PairInput> in = regime_contacts();
  const std::vector<Result> ref = batched<15>(p, in, 1e-3, 0);
  // Shifted by one lane, by a part of a vector, and across a batch boundary; the last batch is
  // padded differently each time.
  for (int offset : {1, kLanes / 2 + 1, PairBatch::kCapacity - 1}) {
    SCOPED_TRACE(::testing::Message() << "offset " << offset);
    const std::vector<Result> moved = batched<15>(p, in, 1e-3, offset);
    ASSERT_EQ(moved.size(), ref.size());
    for (std::size_t c = 0; c < ref.size(); ++c) {
      ASSERT_EQ(moved[c].ok, ref[c].ok) << "contact " << c;
      if (!ref[c].ok) continue;
      // Bitwise: every lane runs the same instructions.
      for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(moved[c].force[a], ref[c].force[a]) << "contact " << c;
        EXPECT_EQ(moved[c].torque_i[a], ref[c].torque_i[a]) << "contact " << c;
        EXPECT_EQ(moved[c].torque_j[a], ref[c].torque_j[a]) << "contact " << c;
        EXPECT_EQ(moved[c].xi[a], ref[c].xi[a]) << "contact " << c;
      }
      EXPECT_EQ(moved[c].delta_ref, ref[c].delta_ref) << "contact " << c;
    }
  }
}

}  // namespace
}  // namespace hopper
