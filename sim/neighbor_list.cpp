#include "sim/neighbor_list.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sim/numerical_failure.hpp"

namespace hopper {

namespace {

struct Grid {
  Vec3 lo;
  double cell = 1;
  std::int64_t nx = 1, ny = 1, nz = 1;

  std::int64_t coord(double v, double o, std::int64_t n) const {
    auto c = static_cast<std::int64_t>(std::floor((v - o) / cell));
    return std::clamp<std::int64_t>(c, 0, n - 1);
  }
  std::int64_t index(const Vec3& x) const {
    return (coord(x.z(), lo.z(), nz) * ny + coord(x.y(), lo.y(), ny)) * nx +
           coord(x.x(), lo.x(), nx);
  }
};

Grid make_grid(const std::vector<Vec3>& x, const std::vector<std::uint32_t>& kept, double cell) {
  Grid g;
  g.cell = cell;
  Vec3 lo = x[kept[0]], hi = x[kept[0]];
  for (std::uint32_t k : kept) {
    lo = lo.cwiseMin(x[k]);
    hi = hi.cwiseMax(x[k]);
  }
  g.lo = lo;
  const Vec3 ext = hi - lo;
  // Counted in double first: particles far apart give counts whose product (or each one)
  // overflows an integer.
  const auto cells_of = [&](double e) { return std::floor(e / cell) + 1.0; };
  const auto n_of = [&](double e) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(cells_of(e)));
  };
  if (!(ext.allFinite()) || cells_of(ext.x()) * cells_of(ext.y()) * cells_of(ext.z()) > 2e8) {
    throw NumericalFailure("particles have spread over " + std::to_string(ext.x()) + " x " +
                             std::to_string(ext.y()) + " x " + std::to_string(ext.z()) +
                             " d: the simulation has blown up (a time step too large for the "
                             "material, or particles placed overlapping or outside the walls)");
  }
  g.nx = n_of(ext.x());
  g.ny = n_of(ext.y());
  g.nz = n_of(ext.z());
  return g;
}

}  // namespace

void build_transpose(NeighborList& list, std::size_t n) {
  list.in_start.assign(n + 1, 0);
  for (std::uint32_t jj : list.j) ++list.in_start[jj + 1];
  for (std::size_t q = 0; q < n; ++q) list.in_start[q + 1] += list.in_start[q];
  list.in_entry.resize(list.j.size());
  std::vector<std::uint32_t>& fill = list.scratch.fill;
  fill.assign(list.in_start.begin(), list.in_start.end() - 1);
  list.in_pos.resize(list.j.size());
  for (std::uint32_t e = 0; e < list.j.size(); ++e) {
    list.in_pos[e] = fill[list.j[e]]++;
    list.in_entry[list.in_pos[e]] = e;
  }
}

RebuildResult rebuild_neighbor_list(Particles& p, NeighborList& list, double removal_z,
                                    int threads) {
  RebuildResult result;
  const std::size_t n_old = p.size();

  // Old storage index of every id, to carry histories over by id pair.
  std::int64_t max_id = -1;
  for (std::int64_t id : p.id) max_id = std::max(max_id, id);
  std::vector<std::int64_t>& old_index = list.scratch.old_index;
  old_index.assign(static_cast<std::size_t>(max_id + 1), -1);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::size_t k = 0; k < n_old; ++k) old_index[p.id[k]] = static_cast<std::int64_t>(k);

  // (1) keep the particles above removal_z, (2) in cell order (a stable counting sort, so the
  // order is a pure function of the state).
  std::vector<std::uint32_t>& kept = list.scratch.kept;
  kept.clear();
  for (std::size_t k = 0; k < n_old; ++k) {
    if (p.x[k].z() >= removal_z) kept.push_back(static_cast<std::uint32_t>(k));
  }
  result.removed = static_cast<std::int64_t>(n_old - kept.size());

  double r_max = 0;
  for (std::uint32_t k : kept) r_max = std::max(r_max, p.radius[k]);
  const double cutoff = 2.0 * r_max + list.skin;

  std::vector<std::uint32_t>& order = result.order;
  std::vector<std::uint32_t>& cell_start = list.scratch.cell_start;
  Grid grid;
  if (!kept.empty()) {
    grid = make_grid(p.x, kept, cutoff);
    const std::size_t n_cells = static_cast<std::size_t>(grid.nx * grid.ny * grid.nz);
    std::vector<std::uint32_t>& cell_of = list.scratch.cell_of;
    cell_of.resize(kept.size());
    cell_start.assign(n_cells + 1, 0);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (std::size_t a = 0; a < kept.size(); ++a) {
      cell_of[a] = static_cast<std::uint32_t>(grid.index(p.x[kept[a]]));
    }
    for (std::size_t a = 0; a < kept.size(); ++a) ++cell_start[cell_of[a] + 1];
    for (std::size_t c = 0; c < n_cells; ++c) cell_start[c + 1] += cell_start[c];
    std::vector<std::uint32_t>& fill = list.scratch.fill;
    fill.assign(cell_start.begin(), cell_start.end() - 1);
    order.assign(kept.size(), 0);
    for (std::size_t a = 0; a < kept.size(); ++a) order[fill[cell_of[a]]++] = kept[a];
  }
  p.permute(order);
  const std::size_t n = p.size();

  // The current list becomes the previous one; the new one is built into the old buffers.
  NeighborList::Previous& prev = list.prev;
  prev.start.swap(list.start);
  prev.j.swap(list.j);
  prev.history.swap(list.history);
  prev.touching.swap(list.touching);

  // (3) the pair search, two passes (count, then fill) so the list is built in parallel and
  // in a fixed order.
  std::vector<std::uint32_t>& new_start = list.start;
  new_start.assign(n + 1, 0);
  auto for_each_candidate = [&](std::size_t i, auto&& emit) {
    const Vec3& xi = p.x[i];
    const std::int64_t cx = grid.coord(xi.x(), grid.lo.x(), grid.nx);
    const std::int64_t cy = grid.coord(xi.y(), grid.lo.y(), grid.ny);
    const std::int64_t cz = grid.coord(xi.z(), grid.lo.z(), grid.nz);
    for (std::int64_t z = std::max<std::int64_t>(0, cz - 1); z <= std::min(grid.nz - 1, cz + 1);
         ++z)
      for (std::int64_t y = std::max<std::int64_t>(0, cy - 1); y <= std::min(grid.ny - 1, cy + 1);
           ++y) {
        const std::int64_t row = (z * grid.ny + y) * grid.nx;
        const std::size_t c0 = static_cast<std::size_t>(row + std::max<std::int64_t>(0, cx - 1));
        const std::size_t c1 = static_cast<std::size_t>(row + std::min(grid.nx - 1, cx + 1));
        // Cells c0..c1 are contiguous in storage after the sort.
        for (std::uint32_t jj =
                 std::max<std::uint32_t>(cell_start[c0], static_cast<std::uint32_t>(i + 1));
             jj < cell_start[c1 + 1]; ++jj) {
          const double reach = p.radius[i] + p.radius[jj] + list.skin;
          // emit(jj, in reach): a candidate is in reach about a third of the time, at random,
          // so the callers count and store without a branch on it.
          emit(jj, (p.x[jj] - xi).squaredNorm() < reach * reach);
        }
      }
  };
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t count = 0;
    for_each_candidate(i, [&](std::uint32_t, bool in_reach) { count += in_reach ? 1 : 0; });
    new_start[i + 1] = count;
  }
  for (std::size_t i = 0; i < n; ++i) new_start[i + 1] += new_start[i];
  std::vector<std::uint32_t>& new_j = list.j;
  std::vector<ContactHistory>& new_hist = list.history;
  new_j.resize(new_start[n]);
  new_hist.resize(new_start[n]);
#pragma omp parallel num_threads(threads)
  {
    // The row's candidates, every one stored and the count advanced by whether it is in reach
    // (no branch on it); then sorted and copied into the list.
    std::vector<std::uint32_t> row(64);
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      std::size_t m = 0;
      for_each_candidate(i, [&](std::uint32_t jj, bool in_reach) {
        if (m == row.size()) row.resize(2 * row.size());
        row[m] = jj;
        m += in_reach ? 1 : 0;
      });
      std::copy(row.begin(), row.begin() + static_cast<std::ptrdiff_t>(m),
                new_j.begin() + new_start[i]);
      // Entries of one row are sorted by j so the list does not depend on cell visiting order.
      std::sort(new_j.begin() + new_start[i], new_j.begin() + new_start[i + 1]);
      for (std::uint32_t e = new_start[i]; e < new_start[i + 1]; ++e)
        new_hist[e] = ContactHistory{};
      // (4) carry histories over: look the pair up in the old row of its lower old index.
      if (prev.start.empty()) continue;
      for (std::uint32_t e = new_start[i]; e < new_start[i + 1]; ++e) {
        std::int64_t a = old_index[p.id[i]], b = old_index[p.id[new_j[e]]];
        // The spring is the displacement of the first particle of the entry relative to the
        // second: when the sort swaps the two, it changes sign.
        const bool flipped = a > b;
        if (flipped) std::swap(a, b);
        for (std::uint32_t o = prev.start[a]; o < prev.start[a + 1]; ++o) {
          if (prev.j[o] == b) {
            if (prev.touching[o]) {
              new_hist[e] = prev.history[o];
              if (flipped) new_hist[e].flip();
            }
            break;
          }
        }
      }
    }
  }
  const std::size_t entries = list.j.size();
  list.touching.resize(entries);
  list.slot.resize(entries);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::size_t e = 0; e < entries; ++e) {
    list.touching[e] = 0;
    list.slot[e] = NeighborList::Slot{Vec3::Zero(), Vec3::Zero()};
  }

  // (5) the transpose.
  build_transpose(list, n);

  list.x_ref.resize(n);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::size_t i = 0; i < n; ++i) list.x_ref[i] = p.x[i];
  ++list.builds;
  return result;
}

}  // namespace hopper
