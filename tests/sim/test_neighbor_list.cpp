// sim/neighbor_list.*, the rebuild alone: the pairs within reach (against every pair), the
// transpose, removal below removal_z, and the contact histories carried across a rebuild by id
// pair, flipped when the sort stores a pair the other way round, dropped when a pair is out of
// reach or was not touching.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>
#include <utility>

#include "sim/neighbor_list.hpp"
#include "sim/sources.hpp"

namespace hopper {
namespace {

Particles random_cloud(int n, double box, std::uint64_t seed) {
  Particles p;
  Random rng(seed);
  for (int k = 0; k < n; ++k) {
    const Vec3 x(rng.uniform(0, box), rng.uniform(0, box), rng.uniform(0, box));
    p.add(k, x, Vec3::Zero(), Vec3::Zero(), rng.uniform(0.4, 0.5), 1.909859317102744);
  }
  return p;
}

using IdPair = std::pair<std::int64_t, std::int64_t>;

// Every listed pair as (id of the entry's i, id of its j).
std::set<IdPair> listed(const Particles& p, const NeighborList& l) {
  std::set<IdPair> out;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::uint32_t k = l.start[i]; k < l.start[i + 1]; ++k) {
      EXPECT_GT(l.j[k], i) << "a half list: j > i";
      out.insert({p.id[i], p.id[l.j[k]]});
    }
  }
  return out;
}

TEST(NeighborList, ListsExactlyThePairsWithinReach) {
  Particles p = random_cloud(600, 9.0, 3);
  NeighborList l;
  l.skin = 0.1;
  rebuild_neighbor_list(p, l, -1e9, 2);
  std::set<std::pair<std::int64_t, std::int64_t>> want;
  for (std::size_t a = 0; a < p.size(); ++a) {
    for (std::size_t b = a + 1; b < p.size(); ++b) {
      const double reach = p.radius[a] + p.radius[b] + l.skin;
      if ((p.x[a] - p.x[b]).squaredNorm() < reach * reach) {
        want.insert({std::min(p.id[a], p.id[b]), std::max(p.id[a], p.id[b])});
      }
    }
  }
  std::set<IdPair> got;
  for (const IdPair& q : listed(p, l)) got.insert({std::min(q.first, q.second), std::max(q.first, q.second)});
  EXPECT_EQ(got, want);
  EXPECT_GT(want.size(), 500u);

  // The transpose: entry k is at position in_pos[k] of its j's column, and nowhere else.
  ASSERT_EQ(l.in_start.back(), l.entries());
  for (std::uint32_t k = 0; k < l.entries(); ++k) {
    const std::uint32_t q = l.in_pos[k];
    EXPECT_EQ(l.in_entry[q], k);
    EXPECT_GE(q, l.in_start[l.j[k]]);
    EXPECT_LT(q, l.in_start[l.j[k] + 1]);
  }
}

TEST(NeighborList, RemovesWhatFellBelowRemovalZ) {
  Particles p = random_cloud(200, 6.0, 4);
  NeighborList l;
  std::set<std::int64_t> above;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.x[k].z() >= 2.0) above.insert(p.id[k]);
  }
  const RebuildResult r = rebuild_neighbor_list(p, l, 2.0, 1);
  EXPECT_EQ(static_cast<std::size_t>(r.removed), 200 - above.size());
  EXPECT_EQ(std::set<std::int64_t>(p.id.begin(), p.id.end()), above);
  EXPECT_EQ(r.order.size(), above.size());
}

// A history that says which pair it belongs to and which way round it is stored: xi, a
// displacement of the entry's i relative to its j, changes sign with the order; delta_ref is
// the same either way.
ContactHistory tagged(std::int64_t i, std::int64_t j) {
  const double d = static_cast<double>(i - j), s = static_cast<double>(i + j);
  ContactHistory h;
  h.xi = Vec3(d, 0.5 * d * s, 1e-3 * d * d * d);
  h.delta_ref = 1e-3 * static_cast<double>(std::min(i, j) * 1000 + std::max(i, j));
  return h;
}

TEST(NeighborList, CarriesHistoriesByIdPairAndFlipsSwappedPairs) {
  for (const int threads : {1, 2}) {
    Particles p = random_cloud(500, 8.5, 5);
    NeighborList l;
    l.skin = 0.3;
    rebuild_neighbor_list(p, l, -1e9, threads);
    // Every third entry touching, with its tagged history (as stored: entry i, entry j).
    struct Was {
      bool touching;
      std::int64_t i;  // the id stored first
    };
    std::map<IdPair, Was> before;  // by (low id, high id)
    for (std::size_t i = 0; i < p.size(); ++i) {
      for (std::uint32_t k = l.start[i]; k < l.start[i + 1]; ++k) {
        const std::int64_t a = p.id[i], b = p.id[l.j[k]];
        const bool t = (a + b) % 3 == 0;
        l.touching[k] = t ? 1 : 0;
        if (t) l.history[k] = tagged(a, b);
        before[{std::min(a, b), std::max(a, b)}] = {t, a};
      }
    }
    // Move everyone a little (the cell sort reorders; some pairs are stored the other way round
    // after it, some leave reach) and rebuild.
    Random rng(77);
    for (Vec3& x : p.x) x += Vec3(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4));
    rebuild_neighbor_list(p, l, -1e9, threads);
    int carried = 0, flipped = 0, fresh = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      for (std::uint32_t k = l.start[i]; k < l.start[i + 1]; ++k) {
        const std::int64_t a = p.id[i], b = p.id[l.j[k]];
        const auto it = before.find({std::min(a, b), std::max(a, b)});
        const ContactHistory& h = l.history[k];
        if (it == before.end() || !it->second.touching) {
          EXPECT_FALSE(h.any()) << a << "-" << b << ": no history to carry";
          ++fresh;
          continue;
        }
        // Carried: the tag of this pair, seen from how it is stored now.
        const ContactHistory want = tagged(a, b);
        EXPECT_EQ(h.xi, want.xi) << a << "-" << b;
        EXPECT_EQ(h.delta_ref, want.delta_ref) << a << "-" << b;
        ++carried;
        if (it->second.i != a) ++flipped;  // stored the other way round since
      }
      EXPECT_EQ(l.touching.size(), l.entries());
    }
    EXPECT_GT(carried, 100) << "threads " << threads;
    EXPECT_GT(flipped, 10) << "the move must swap some pairs for the test to mean anything";
    EXPECT_GT(fresh, 100);
  }
}

}  // namespace
}  // namespace hopper
