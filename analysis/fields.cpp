#include "analysis/fields.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace hopper {

namespace {

using Mat3 = Eigen::Matrix3d;

// eq. 20-22 with c = cos theta, s = sin theta: A = rotation about z by theta, u_cyl = A^T u,
// T_cyl = A^T T A.
Vec3 cyl(const Vec3& v, double c, double s) {
  return {c * v.x() + s * v.y(), -s * v.x() + c * v.y(), v.z()};
}

Mat3 cyl(const Mat3& t, double c, double s) {
  Mat3 a;
  a << c, -s, 0, s, c, 0, 0, 0, 1;
  return a.transpose() * t * a;
}

}  // namespace

Vec3 to_cylindrical(const Vec3& v, double theta) {
  return cyl(v, std::cos(theta), std::sin(theta));
}

Eigen::Matrix3d to_cylindrical(const Eigen::Matrix3d& t, double theta) {
  return cyl(t, std::cos(theta), std::sin(theta));
}

namespace {

// Items (particles, or contacts by the midpoint of their branch) sorted into a uniform grid of
// cubic cells, z fastest, so that the items of a column of cells within a z range are one
// contiguous run.
class CellIndex {
 public:
  // Returns the permutation: order[k] is the item stored at sorted position k.
  std::vector<std::uint32_t> build(const std::vector<Vec3>& pos, double cell) {
    std::vector<std::uint32_t> order(pos.size());
    if (pos.empty()) {
      nx_ = ny_ = nz_ = 0;
      start_.assign(1, 0);
      return order;
    }
    Vec3 lo = pos[0], hi = pos[0];
    for (const Vec3& p : pos) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    // Far-flung items (a particle falling away) must not make the grid huge.
    const double max_cells = 8.0 * static_cast<double>(pos.size()) + 4096;
    for (;;) {
      const Vec3 n = ((hi - lo) / cell).array().floor() + 1;
      if (n.x() * n.y() * n.z() <= max_cells) break;
      cell *= 1.5;
    }
    cell_ = cell;
    origin_ = lo;
    nx_ = static_cast<int>((hi.x() - lo.x()) / cell) + 1;
    ny_ = static_cast<int>((hi.y() - lo.y()) / cell) + 1;
    nz_ = static_cast<int>((hi.z() - lo.z()) / cell) + 1;
    std::vector<std::uint32_t> key(pos.size());
    start_.assign(static_cast<std::size_t>(nx_) * ny_ * nz_ + 1, 0);
    for (std::size_t k = 0; k < pos.size(); ++k) {
      const int ix = std::min(nx_ - 1, static_cast<int>((pos[k].x() - lo.x()) / cell));
      const int iy = std::min(ny_ - 1, static_cast<int>((pos[k].y() - lo.y()) / cell));
      const int iz = std::min(nz_ - 1, static_cast<int>((pos[k].z() - lo.z()) / cell));
      key[k] = static_cast<std::uint32_t>((ix * ny_ + iy) * nz_ + iz);
      ++start_[key[k] + 1];
    }
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t k = 0; k < pos.size(); ++k)
      order[fill[key[k]]++] = static_cast<std::uint32_t>(k);
    return order;
  }

  // Calls f(begin, end) for runs of sorted positions that hold every item within `radius` of
  // x (and some farther).
  template <class F>
  void visit(const Vec3& x, double radius, F&& f) const {
    if (nx_ == 0) return;
    const double inv = 1 / cell_;
    auto cell = [&](double c, double o, int n) {  // clamped before the cast: no overflow
      return static_cast<int>(std::clamp(std::floor((c - o) * inv), -1.0, static_cast<double>(n)));
    };
    auto range = [&](double c, double o, int n, int& a, int& b) {
      a = std::max(0, cell(c - radius, o, n));
      b = std::min(n - 1, cell(c + radius, o, n));
    };
    int x0, x1, y0, y1;
    range(x.x(), origin_.x(), nx_, x0, x1);
    range(x.y(), origin_.y(), ny_, y0, y1);
    const double r2 = radius * radius;
    for (int ix = x0; ix <= x1; ++ix) {
      const double cx = origin_.x() + ix * cell_;
      const double dx = std::max({0.0, cx - x.x(), x.x() - cx - cell_});
      for (int iy = y0; iy <= y1; ++iy) {
        const double cy = origin_.y() + iy * cell_;
        const double dy = std::max({0.0, cy - x.y(), x.y() - cy - cell_});
        const double rest = r2 - dx * dx - dy * dy;
        if (!(rest > 0)) continue;
        const double rz = std::sqrt(rest);
        const int z0 = std::max(0, cell(x.z() - rz, origin_.z(), nz_));
        const int z1 = std::min(nz_ - 1, cell(x.z() + rz, origin_.z(), nz_));
        if (z1 < z0) continue;
        const std::size_t col = static_cast<std::size_t>(ix * ny_ + iy) * nz_;
        const std::uint32_t b = start_[col + z0], e = start_[col + z1 + 1];
        if (e > b) f(b, e);
      }
    }
  }

 private:
  Vec3 origin_{0, 0, 0};
  double cell_ = 1;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<std::uint32_t> start_;
};

struct PairItem {    // a contact between particles, seen from i
  Vec3 xi, d, f;     // centre of i, branch x_j - x_i, force on i
  Vec3 mdiff, msum;  // torque_i - torque_j, torque_i + torque_j (eq. 16, 17)
  double reach;      // |d| / 2
};

struct WallItem {    // a contact with a wall
  Vec3 xi, d, f, m;  // centre, ray to the contact point, force and torque on i (eq. 18, 19)
  double reach;
};

// One sample ready for probing: particles and contacts in cell grids.
struct Sample {
  double weight = 1;
  CellIndex particle_cells;
  std::vector<double> px, py, pz, mass, inertia;
  std::vector<Vec3> v, w;
  // Per particle, half the sum of m_ij + m_ji over its pair contacts: eq. 17 gathered at the
  // centres (the continuous average's spin supply; only when it is asked for).
  std::vector<Vec3> spin;
  CellIndex pair_cells, wall_cells;
  std::vector<PairItem> pairs;
  std::vector<WallItem> walls;
  double pair_reach = 0, wall_reach = 0;
};

// What the requested fields need summed.
struct Needs {
  bool momentum, kinetic, rotation, couple_kinetic;  // particle sums beyond the density
  bool contact_stress, contact_couple, spin;         // contact sums
  bool contacts() const { return contact_stress || contact_couple || spin; }
};

Needs needs_of(const FieldSelection& f) {
  Needs n{};
  n.momentum = f.velocity || f.stress || f.couple_stress;
  n.kinetic = f.stress;
  n.rotation = f.angular_velocity || f.couple_stress;
  n.couple_kinetic = f.couple_stress;
  n.contact_stress = f.stress;
  n.contact_couple = f.couple_stress;
  n.spin = f.spin_supply;
  return n;
}

Sample prepare(const WeightedSample& ws, double rho_p, const SpatialKernel& g, const Needs& need) {
  if (!ws.snapshot) throw std::invalid_argument("compute_frame: a sample without a snapshot");
  const Snapshot& snap = *ws.snapshot;
  const std::size_t n = snap.position.size();
  if (snap.radius.size() != n || snap.id.size() != n ||
      ((need.momentum || need.kinetic) && snap.velocity.size() != n) ||
      (need.rotation && snap.angular_velocity.size() != n))
    throw std::invalid_argument("compute_frame: snapshot arrays of different lengths");
  for (const Vec3& p : snap.position)
    if (!p.allFinite())
      throw std::invalid_argument("compute_frame: a particle position is not finite");
  Sample s;
  s.weight = ws.weight;
  const std::vector<std::uint32_t> order = s.particle_cells.build(snap.position, 0.5 * g.support());
  s.px.resize(n);
  s.py.resize(n);
  s.pz.resize(n);
  s.mass.resize(n);
  if (need.rotation) s.inertia.resize(n);
  if (need.momentum) s.v.resize(n);
  if (need.rotation) s.w.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = order[k];
    const double r = snap.radius[i];
    s.px[k] = snap.position[i].x();
    s.py[k] = snap.position[i].y();
    s.pz[k] = snap.position[i].z();
    s.mass[k] = rho_p * 4.0 / 3.0 * std::numbers::pi * r * r * r;
    if (need.rotation) s.inertia[k] = 0.4 * s.mass[k] * r * r;
    if (need.momentum) s.v[k] = snap.velocity[i];
    if (need.rotation) s.w[k] = snap.angular_velocity[i];
  }
  if (!need.contacts()) return s;
  if (!snap.has_contacts)
    throw std::invalid_argument(
        "compute_frame: stress, couple stress and spin supply need snapshots with contacts");

  // Particle ids to storage index: a table when the ids are dense enough, else a hash map.
  std::int64_t max_id = -1;
  for (std::int64_t id : snap.id) max_id = std::max(max_id, id);
  std::vector<std::int32_t> table;
  std::unordered_map<std::int64_t, std::int32_t> map;
  const bool dense = max_id < 8 * static_cast<std::int64_t>(n) + 1024;
  if (dense) {
    table.assign(static_cast<std::size_t>(max_id + 1), -1);
    for (std::size_t k = 0; k < n; ++k)
      if (snap.id[k] >= 0) table[snap.id[k]] = static_cast<std::int32_t>(k);
  } else {
    for (std::size_t k = 0; k < n; ++k) map[snap.id[k]] = static_cast<std::int32_t>(k);
  }
  auto index = [&](std::int64_t id) -> std::size_t {
    std::int32_t k = -1;
    if (dense) {
      if (id >= 0 && id <= max_id) k = table[id];
    } else if (auto it = map.find(id); it != map.end()) {
      k = it->second;
    }
    if (k < 0)
      throw std::invalid_argument("compute_frame: a contact names particle " + std::to_string(id) +
                                  ", which is not in the snapshot");
    return static_cast<std::size_t>(k);
  };

  std::vector<std::uint32_t> sorted_at;  // snapshot index -> sorted position
  if (need.spin) {
    sorted_at.resize(n);
    for (std::size_t k = 0; k < n; ++k) sorted_at[order[k]] = static_cast<std::uint32_t>(k);
    s.spin.assign(n, Vec3::Zero());
  }
  std::vector<Vec3> pair_mid, wall_mid;
  for (const ContactRecord& c : snap.contacts) {
    const std::size_t ci = index(c.i);
    const Vec3& xi = snap.position[ci];
    if (c.j >= 0) {
      const std::size_t cj = index(c.j);
      const Vec3 d = snap.position[cj] - xi;
      if (need.spin) {
        const Vec3 half = 0.5 * (c.torque_i + c.torque_j);
        s.spin[sorted_at[ci]] += half;
        s.spin[sorted_at[cj]] += half;
      }
      s.pairs.push_back(
          {xi, d, c.force, c.torque_i - c.torque_j, c.torque_i + c.torque_j, 0.5 * d.norm()});
      s.pair_reach = std::max(s.pair_reach, s.pairs.back().reach);
      pair_mid.push_back(xi + 0.5 * d);
    } else {
      const Vec3 d = c.point - xi;
      s.walls.push_back({xi, d, c.force, c.torque_i, 0.5 * d.norm()});
      s.wall_reach = std::max(s.wall_reach, s.walls.back().reach);
      wall_mid.push_back(xi + 0.5 * d);
    }
  }
  auto sort_by = [](auto& items, const std::vector<std::uint32_t>& o) {
    auto copy = items;
    for (std::size_t k = 0; k < o.size(); ++k) items[k] = copy[o[k]];
  };
  sort_by(s.pairs, s.pair_cells.build(pair_mid, 0.5 * (g.support() + s.pair_reach)));
  sort_by(s.walls, s.wall_cells.build(wall_mid, 0.5 * (g.support() + s.wall_reach)));
  return s;
}

// The time-integrated sums of eq. 9-19 at one point, Cartesian.
struct Sums {
  double rho, lambda;
  Vec3 p, l, spin;             // momentum density, sum h I w, spin supply
  Mat3 k2, j, tc, tw, mc, mw;  // sum h m v v, sum h I v w, contact and wall stress and couple
  void clear() {
    rho = lambda = 0;
    p.setZero();
    l.setZero();
    spin.setZero();
    k2.setZero();
    j.setZero();
    tc.setZero();
    tw.setZero();
    mc.setZero();
    mw.setZero();
  }
};

template <bool kMomentum, bool kKinetic, bool kRotation, bool kCouple>
void add_particles(const Sample& s, const SpatialKernel& g, const Vec3& x, Sums& out) {
  const double r2 = g.support() * g.support();
  double rho = 0, lambda = 0;
  Vec3 p = Vec3::Zero(), l = Vec3::Zero();
  double kxx = 0, kxy = 0, kxz = 0, kyy = 0, kyz = 0, kzz = 0;
  Mat3 j = Mat3::Zero();
  s.particle_cells.visit(x, g.support(), [&](std::uint32_t b, std::uint32_t e) {
    for (std::uint32_t k = b; k < e; ++k) {
      const double dx = s.px[k] - x.x(), dy = s.py[k] - x.y(), dz = s.pz[k] - x.z();
      const double d2 = dx * dx + dy * dy + dz * dz;
      if (!(d2 < r2)) continue;
      const double h = g.at_squared(d2);
      if (h == 0) continue;
      const double hm = h * s.mass[k];
      rho += hm;  // eq. 9
      if constexpr (kMomentum) {
        const Vec3& v = s.v[k];
        p += hm * v;  // eq. 10
        if constexpr (kKinetic) {
          kxx += hm * v.x() * v.x();
          kxy += hm * v.x() * v.y();
          kxz += hm * v.x() * v.z();
          kyy += hm * v.y() * v.y();
          kyz += hm * v.y() * v.z();
          kzz += hm * v.z() * v.z();
        }
      }
      if constexpr (kRotation) {
        const double hi = h * s.inertia[k];
        lambda += hi;  // eq. 11
        l += hi * s.w[k];
        if constexpr (kCouple) j += hi * s.v[k] * s.w[k].transpose();  // eq. 16, kinetic part
      }
    }
  });
  const double ws = s.weight;
  out.rho += ws * rho;
  if constexpr (kMomentum) out.p += ws * p;
  if constexpr (kKinetic) {
    Mat3 k2;
    k2 << kxx, kxy, kxz, kxy, kyy, kyz, kxz, kyz, kzz;
    out.k2 += ws * k2;
  }
  if constexpr (kRotation) {
    out.lambda += ws * lambda;
    out.l += ws * l;
  }
  if constexpr (kCouple) out.j += ws * j;
}

template <bool kStress, bool kCouple, bool kSpin>
void add_contacts(const Sample& s, const SpatialKernel& g, const Vec3& x, Sums& out) {
  const double ws = s.weight, R = g.support(), r2 = R * R;
  Mat3 tc = Mat3::Zero(), mc = Mat3::Zero(), tw = Mat3::Zero(), mw = Mat3::Zero();
  Vec3 spin = Vec3::Zero();
  s.pair_cells.visit(x, R + s.pair_reach, [&](std::uint32_t b, std::uint32_t e) {
    for (std::uint32_t k = b; k < e; ++k) {
      const PairItem& c = s.pairs[k];
      const Vec3 a = c.xi - x;
      const double reach = R + c.reach;
      if (!((a + 0.5 * c.d).squaredNorm() < reach * reach)) continue;
      if constexpr (kStress || kCouple) {
        const double gij = g.line_integral(a, a + c.d);  // eq. 15: g_ij of the branch
        if (gij != 0) {
          if constexpr (kStress) tc += gij * c.d * c.f.transpose();
          if constexpr (kCouple) mc += (0.5 * gij) * c.d * c.mdiff.transpose();
        }
      }
      if constexpr (kSpin) {  // eq. 17
        const double ai = a.squaredNorm(), aj = (a + c.d).squaredNorm();
        const double hij = (ai < r2 ? g.at_squared(ai) : 0) + (aj < r2 ? g.at_squared(aj) : 0);
        if (hij != 0) spin += (0.5 * hij) * c.msum;
      }
    }
  });
  if constexpr (kStress || kCouple) {
    s.wall_cells.visit(x, R + s.wall_reach, [&](std::uint32_t b, std::uint32_t e) {
      for (std::uint32_t k = b; k < e; ++k) {
        const WallItem& c = s.walls[k];
        const Vec3 a = c.xi - x;
        const double reach = R + c.reach;
        if (!((a + 0.5 * c.d).squaredNorm() < reach * reach)) continue;
        const double gb = g.line_integral(a, a + c.d);  // eq. 18: centre to contact point
        if (gb == 0) continue;
        if constexpr (kStress) tw += gb * c.d * c.f.transpose();
        if constexpr (kCouple) mw += gb * c.d * c.m.transpose();  // eq. 19
      }
    });
  }
  if constexpr (kStress) {
    out.tc += ws * tc;
    out.tw += ws * tw;
  }
  if constexpr (kCouple) {
    out.mc += ws * mc;
    out.mw += ws * mw;
  }
  if constexpr (kSpin) out.spin += ws * spin;
}

using ParticleFn = void (*)(const Sample&, const SpatialKernel&, const Vec3&, Sums&);

template <bool a, bool b, bool c>
ParticleFn pick_particles_3(bool d) {
  return d ? &add_particles<a, b, c, true> : &add_particles<a, b, c, false>;
}
template <bool a, bool b>
ParticleFn pick_particles_2(bool c, bool d) {
  return c ? pick_particles_3<a, b, true>(d) : pick_particles_3<a, b, false>(d);
}
template <bool a>
ParticleFn pick_particles_1(bool b, bool c, bool d) {
  return b ? pick_particles_2<a, true>(c, d) : pick_particles_2<a, false>(c, d);
}
ParticleFn pick_particles(const Needs& n) {
  // The kinetic sums need the momentum; the couple sums need the rotation.
  return n.momentum ? pick_particles_1<true>(n.kinetic, n.rotation, n.couple_kinetic)
                    : pick_particles_1<false>(false, n.rotation, false);
}

template <bool a, bool b>
ParticleFn pick_contacts_2(bool c) {
  return c ? &add_contacts<a, b, true> : &add_contacts<a, b, false>;
}
template <bool a>
ParticleFn pick_contacts_1(bool b, bool c) {
  return b ? pick_contacts_2<a, true>(c) : pick_contacts_2<a, false>(c);
}
ParticleFn pick_contacts(const Needs& n) {
  if (!n.contacts()) return nullptr;
  return n.contact_stress ? pick_contacts_1<true>(n.contact_couple, n.spin)
                          : pick_contacts_1<false>(n.contact_couple, n.spin);
}

// The fields at one point, Cartesian (eq. 9-19 from the sums).
struct PointValues {
  double rho;
  Vec3 u, omega, spin;
  Mat3 tk, tc, tw, mk, mc, mw;
};

PointValues finish(const Sums& s) {
  PointValues v;
  v.rho = s.rho;
  v.u = s.rho > 0 ? Vec3(s.p / s.rho) : Vec3::Zero();
  v.omega = s.lambda > 0 ? Vec3(s.l / s.lambda) : Vec3::Zero();
  // sum h m v' v' = sum h m v v - rho u u (time-integrated, v' = v - u(x))
  v.tk = -(s.k2 - s.p * v.u.transpose());
  // sum h I v' w = sum h I v w - u (sum h I w)
  v.mk = -(s.j - v.u * s.l.transpose());
  v.tc = s.tc;
  v.tw = s.tw;
  v.mc = s.mc;
  v.mw = s.mw;
  v.spin = s.spin;
  return v;
}

class Engine {
 public:
  Engine(const std::vector<WeightedSample>& samples, const AveragingSettings& st, double rho_p)
      : g_(st.kernel, st.spatial_width), need_(needs_of(st.fields)) {
    if (!(rho_p > 0)) throw std::invalid_argument("compute_frame: particle density must be > 0");
    for (const WeightedSample& ws : samples) {
      if (ws.weight == 0) continue;
      samples_.push_back(prepare(ws, rho_p, g_, need_));
    }
    particles_ = pick_particles(need_);
    contacts_ = pick_contacts(need_);
  }
  const std::vector<Sample>& samples() const { return samples_; }
  const SpatialKernel& kernel() const { return g_; }
  const Needs& needs() const { return need_; }
  void sums_at(const Vec3& x, Sums& out) const {
    out.clear();
    for (const Sample& s : samples_) {
      particles_(s, g_, x, out);
      if (contacts_) contacts_(s, g_, x, out);
    }
  }

 private:
  SpatialKernel g_;
  Needs need_;
  std::vector<Sample> samples_;
  ParticleFn particles_ = nullptr, contacts_ = nullptr;
};

void put(std::vector<double>& a, std::size_t i, double weight, const Vec3& v) {
  for (int c = 0; c < 3; ++c) a[3 * i + c] += weight * v[c];
}
void put(std::vector<double>& a, std::size_t i, double weight, const Mat3& t) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a[9 * i + 3 * r + c] += weight * t(r, c);  // row-major
}
void sum_parts(std::vector<double>& total, const std::vector<double>& a,
               const std::vector<double>& b, const std::vector<double>& c) {
  for (std::size_t i = 0; i < total.size(); ++i) total[i] = a[i] + b[i] + c[i];
}

// Sizes the arrays of the selected fields to n points, zeroed.
template <class Frame>
void allocate(Frame& f, const FieldSelection& sel, std::size_t n) {
  if (sel.density) f.density.assign(n, 0);
  if (sel.velocity) f.velocity.assign(3 * n, 0);
  if (sel.angular_velocity) f.angular_velocity.assign(3 * n, 0);
  if (sel.spin_supply) f.spin_supply.assign(3 * n, 0);
  if (sel.stress)
    for (auto* a : {&f.stress, &f.stress_kinetic, &f.stress_contact, &f.stress_wall})
      a->assign(9 * n, 0);
  if (sel.couple_stress)
    for (auto* a : {&f.couple_stress, &f.couple_stress_kinetic, &f.couple_stress_contact,
                    &f.couple_stress_wall})
      a->assign(9 * n, 0);
}

// Adds weight * (the values at one point, turned into the basis (c, s)) to point i.
template <class Frame>
void accumulate(Frame& f, const FieldSelection& sel, std::size_t i, const PointValues& v, double c,
                double s, double weight) {
  if (sel.density) f.density[i] += weight * v.rho;
  if (sel.velocity) put(f.velocity, i, weight, cyl(v.u, c, s));
  if (sel.angular_velocity) put(f.angular_velocity, i, weight, cyl(v.omega, c, s));
  if (sel.spin_supply) put(f.spin_supply, i, weight, cyl(v.spin, c, s));
  if (sel.stress) {
    put(f.stress_kinetic, i, weight, cyl(v.tk, c, s));
    put(f.stress_contact, i, weight, cyl(v.tc, c, s));
    put(f.stress_wall, i, weight, cyl(v.tw, c, s));
  }
  if (sel.couple_stress) {
    put(f.couple_stress_kinetic, i, weight, cyl(v.mk, c, s));
    put(f.couple_stress_contact, i, weight, cyl(v.mc, c, s));
    put(f.couple_stress_wall, i, weight, cyl(v.mw, c, s));
  }
}

template <class Frame>
void totals(Frame& f, const FieldSelection& sel) {
  if (sel.stress) sum_parts(f.stress, f.stress_kinetic, f.stress_contact, f.stress_wall);
  if (sel.couple_stress)
    sum_parts(f.couple_stress, f.couple_stress_kinetic, f.couple_stress_contact,
              f.couple_stress_wall);
}

// ---- The continuous azimuthal average (azimuthal_samples 0): ring kernels on a lattice ----
//
// A point at radius r_p, azimuth phi_p and height z_p is seen from the ring of a grid point
// (r, z) at squared distances (r - r_p)^2 + (z - z_p)^2 + 4 r r_p sin^2(alpha/2), alpha = theta -
// phi_p, and the basis at theta is the one at phi_p turned by alpha (eq. 20-22). A vector q or
// tensor M the point carries, written in the basis at phi_p, therefore adds to the ring's
// average, g being even in alpha (H_m: SpatialKernel::ring_harmonics),
//   u_r += H_1 q_r, u_th += H_1 q_th, u_z += H_0 q_z,
//   T_rr, T_thth += H_0 (M_rr + M_thth)/2 +- H_2 (M_rr - M_thth)/2,
//   T_rth, T_thr += +-H_0 (M_rth - M_thr)/2 + H_2 (M_rth + M_thr)/2,
//   T_rz, T_thz, T_zr, T_zth += H_1 M_.., T_zz += H_0 M_zz:
// every sum is a channel carried by one harmonic. The points (particles, and the Gauss-Legendre
// points of branches and wall rays) are spread onto a lattice in (r_p, z_p) of spacing
// delta = h / per_cell by cubic Lagrange weights, and each grid point gathers the lattice
// through H_m tabulated at the lattice's offsets (z is translation invariant, so one table per
// (r_i, r_k) serves every z).

// Where the parts of a vector or tensor sit among a lattice's channels.
struct VecSlots {
  int z = -1, r = -1, t = -1;  // z by H_0; r, theta by H_1
};
struct TenSlots {
  int mean = -1, skew = -1, zz = -1;       // H_0: (M_rr + M_thth)/2, (M_rth - M_thr)/2, M_zz
  int rz = -1, tz = -1, zr = -1, zt = -1;  // H_1
  int diff = -1, sym = -1;                 // H_2: (M_rr - M_thth)/2, (M_rth + M_thr)/2
};

// Hands out channels by harmonic, each harmonic's in a run starting at base[m].
class SlotCounter {
 public:
  explicit SlotCounter(const std::array<int, 3>& base) : next_(base) {}
  int scalar() { return next_[0]++; }
  VecSlots vec() { return {next_[0]++, next_[1]++, next_[1]++}; }
  TenSlots ten() {
    TenSlots t;
    t.mean = next_[0]++;
    t.skew = next_[0]++;
    t.zz = next_[0]++;
    t.rz = next_[1]++;
    t.tz = next_[1]++;
    t.zr = next_[1]++;
    t.zt = next_[1]++;
    t.diff = next_[2]++;
    t.sym = next_[2]++;
    return t;
  }
  const std::array<int, 3>& next() const { return next_; }

 private:
  std::array<int, 3> next_;
};

struct ChannelGroup {
  int begin, end, harmonic;
};

// The channels of one kind of point, from make(SlotCounter&): counted once, then placed from
// `offset` on, grouped by harmonic (the groups appended to `groups`); `offset` moves past them.
template <class Make>
auto place_channels(int& offset, std::vector<ChannelGroup>& groups, Make make) {
  SlotCounter count({0, 0, 0});
  make(count);
  const std::array<int, 3> n = count.next();
  SlotCounter place({offset, offset + n[0], offset + n[0] + n[1]});
  auto slots = make(place);
  for (int m = 0; m < 3; ++m) {
    if (n[m] > 0) groups.push_back({offset, offset + n[m], m});
    offset += n[m];
  }
  return slots;
}

void put_slots(double* ch, const VecSlots& s, const Vec3& q) {
  ch[s.r] = q.x();
  ch[s.t] = q.y();
  ch[s.z] = q.z();
}
void put_slots(double* ch, const TenSlots& s, const Mat3& m) {
  ch[s.mean] = 0.5 * (m(0, 0) + m(1, 1));
  ch[s.diff] = 0.5 * (m(0, 0) - m(1, 1));
  ch[s.skew] = 0.5 * (m(0, 1) - m(1, 0));
  ch[s.sym] = 0.5 * (m(0, 1) + m(1, 0));
  ch[s.zz] = m(2, 2);
  ch[s.rz] = m(0, 2);
  ch[s.tz] = m(1, 2);
  ch[s.zr] = m(2, 0);
  ch[s.zt] = m(2, 1);
}
Vec3 get_slots(const double* ch, const VecSlots& s) { return {ch[s.r], ch[s.t], ch[s.z]}; }
Mat3 get_slots(const double* ch, const TenSlots& s) {
  Mat3 m;
  m << ch[s.mean] + ch[s.diff], ch[s.skew] + ch[s.sym], ch[s.rz],  //
      ch[s.sym] - ch[s.skew], ch[s.mean] - ch[s.diff], ch[s.tz],   //
      ch[s.zr], ch[s.zt], ch[s.zz];
  return m;
}

// The lattice: r_k = (k - kGhost) delta (the ghosts at r < 0 take the weights a point near the
// axis spreads there; a ring sees a point at -r_p as one at r_p and azimuth + pi, so its H_1 is
// that at r_p negated), z_l = z_min + l delta, so that the grid's z_j = z_min + j h is l = j
// per_cell. delta = h / per_cell is at most support / kLatticePerSupport.
constexpr int kGhost = 2;
constexpr double kLatticePerSupport = 64;

struct RingGeometry {
  double support = 0, delta = 0;
  int per_cell = 1, nr = 0, nk = 0;  // nk: r nodes up to r_max + support and the stencil
  double r_max = 0, z_min = 0, z_max = 0;
  RingGeometry(const SpatialKernel& g, const FieldGrid& grid, std::size_t nr_points) {
    support = g.support();
    per_cell =
        std::max(1, static_cast<int>(std::ceil(grid.spacing * kLatticePerSupport / support)));
    delta = grid.spacing / per_cell;
    nr = static_cast<int>(nr_points);
    r_max = (nr - 1) * grid.spacing;
    z_min = grid.z_min;
    z_max = grid.z_max;
    nk = static_cast<int>((r_max + support) / delta) + kGhost + 4;
  }
  double r_node(int k) const { return (k - kGhost) * delta; }
  // Whether a point can reach a grid point (its ring kernels vanish beyond the support).
  bool reaches(double r, double z) const {
    return r < r_max + support && z > z_min - support && z < z_max + support;
  }
};

// H_0, H_1, H_2 of grid ring i and lattice column k at z offsets l delta, l = 0..lmax(i, k).
struct RingTable {
  std::vector<int> lmax;           // per (i * nk + k); -1: out of reach
  std::vector<std::size_t> start;  // per (i * nk + k): into h
  std::vector<double> h;           // 3 per offset
};

RingTable ring_table(const SpatialKernel& g, const RingGeometry& geo, const std::vector<double>& r,
                     const std::function<bool()>& cancelled) {
  RingTable t;
  const std::size_t pairs = static_cast<std::size_t>(geo.nr) * geo.nk;
  t.lmax.assign(pairs, -1);
  t.start.assign(pairs, 0);
  std::size_t total = 0;
  const double R = geo.support;
  for (std::size_t p = 0; p < pairs; ++p) {
    const int i = static_cast<int>(p / geo.nk), k = static_cast<int>(p % geo.nk);
    const double dr = r[i] - std::abs(geo.r_node(k));
    if (!(std::abs(dr) < R)) continue;
    t.lmax[p] = static_cast<int>(std::sqrt(R * R - dr * dr) / geo.delta);
    t.start[p] = total;
    total += 3 * static_cast<std::size_t>(t.lmax[p] + 1);
  }
  t.h.assign(total, 0);
  const auto n = static_cast<std::int64_t>(pairs);
#pragma omp parallel for schedule(dynamic, 8)
  for (std::int64_t p = 0; p < n; ++p) {
    if (t.lmax[p] < 0 || cancelled()) continue;
    const int i = static_cast<int>(p / geo.nk), k = static_cast<int>(p % geo.nk);
    const double rk = geo.r_node(k), ra = std::abs(rk);
    const double dr = r[i] - ra, b = 4 * r[i] * ra;
    double* h = &t.h[t.start[p]];
    for (int l = 0; l <= t.lmax[p]; ++l) {
      const double dz = l * geo.delta;
      const std::array<double, 3> hm = g.ring_harmonics(dr * dr + dz * dz, b);
      h[3 * l] = hm[0];
      h[3 * l + 1] = rk < 0 ? -hm[1] : hm[1];
      h[3 * l + 2] = hm[2];
    }
  }
  return t;
}

// Cubic Lagrange weights of the nodes floor(u) - 1 .. floor(u) + 2 at u (lattice units).
std::array<double, 4> lagrange4(double t) {
  return {-t * (t - 1) * (t - 2) / 6, (t + 1) * (t - 1) * (t - 2) / 2, -(t + 1) * t * (t - 2) / 2,
          (t + 1) * t * (t - 1) / 6};
}

// One lattice: channels per node, its z rows [row_lo, row_lo + rows) (the points' extent).
class RingLattice {
 public:
  RingLattice(const RingGeometry& geo, int channels, std::vector<ChannelGroup> groups, double z_lo,
              double z_hi)
      : geo_(geo), channels_(channels), groups_(std::move(groups)) {
    row_lo_ = static_cast<int>(std::floor((z_lo - geo.z_min) / geo.delta)) - 2;
    rows_ = static_cast<int>(std::floor((z_hi - geo.z_min) / geo.delta)) + 3 - row_lo_ + 1;
    q_.assign(static_cast<std::size_t>(geo.nk) * rows_ * channels_, 0);
    used_.assign(geo.nk, 0);
  }
  int channels() const { return channels_; }

  // Spreads points 0..n-1: at(id) their Cartesian position, fill(id, c, s, ch) their channels
  // (zeroed before; in the basis at their azimuth, cos c and sin s). Parallel over blocks of
  // columns, each node's sum in the order of the points whatever the thread count.
  template <class At, class Fill>
  void spread(std::size_t n, At at, Fill fill, const std::function<bool()>& cancelled) {
    struct Where {
      double r, z, c, s;
    };
    std::vector<Where> where(n);
    std::vector<std::uint32_t> count(static_cast<std::size_t>(geo_.nk) + 1, 0);
    std::vector<int> col(n, -1);
    for (std::size_t id = 0; id < n; ++id) {
      const Vec3 x = at(id);
      const double r = std::hypot(x.x(), x.y());
      if (!geo_.reaches(r, x.z())) continue;
      where[id] = {r, x.z(), r > 0 ? x.x() / r : 1.0, r > 0 ? x.y() / r : 0.0};
      col[id] = static_cast<int>(r / geo_.delta) + kGhost;  // the stencil: col - 1 .. col + 2
      ++count[col[id] + 1];
    }
    for (std::size_t k = 1; k < count.size(); ++k) count[k] += count[k - 1];
    std::vector<std::uint32_t> sorted(count.back());
    {
      std::vector<std::uint32_t> fill_at(count.begin(), count.end() - 1);
      for (std::size_t id = 0; id < n; ++id)
        if (col[id] >= 0) sorted[fill_at[col[id]]++] = static_cast<std::uint32_t>(id);
    }
    constexpr int kBlock = 8;
    const int blocks = (geo_.nk + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(dynamic, 1)
    for (int blk = 0; blk < blocks; ++blk) {
      if (cancelled()) continue;
      const int kb = blk * kBlock, ke = std::min(geo_.nk, kb + kBlock);
      std::array<double, kMaxChannels> ch;
      for (int key = std::max(0, kb - 2); key <= std::min(geo_.nk - 1, ke); ++key) {
        for (std::uint32_t a = count[key]; a < count[key + 1]; ++a) {
          const std::uint32_t id = sorted[a];
          const Where& w = where[id];
          std::fill(ch.begin(), ch.begin() + channels_, 0.0);
          fill(id, w.c, w.s, ch.data());
          const double ur = w.r / geo_.delta + kGhost, uz = (w.z - geo_.z_min) / geo_.delta;
          const double fz = std::floor(uz);
          const std::array<double, 4> wr = lagrange4(ur - key), wz = lagrange4(uz - fz);
          const int row = static_cast<int>(fz) - 1 - row_lo_;
          for (int da = 0; da < 4; ++da) {
            const int k = key - 1 + da;
            if (k < kb || k >= ke) continue;
            used_[k] = 1;
            double* qk = &q_[(static_cast<std::size_t>(k) * rows_ + row) * channels_];
            for (int db = 0; db < 4; ++db) {
              const double wt = wr[da] * wz[db];
              double* qr = qk + static_cast<std::size_t>(db) * channels_;
              for (int c = 0; c < channels_; ++c) qr[c] += wt * ch[c];
            }
          }
        }
      }
    }
  }

  // The grid point (i, j)'s channel sums: sum over the lattice of H_m(r_i, r_k, z_j - z_l) Q_kl,
  // into out[0 .. channels).
  void gather(const RingTable& t, int i, int j, double* out) const {
    std::fill(out, out + channels_, 0.0);
    const int l0 = j * geo_.per_cell - row_lo_;
    for (int k = 0; k < geo_.nk; ++k) {
      const std::size_t p = static_cast<std::size_t>(i) * geo_.nk + k;
      const int lm = t.lmax[p];
      if (lm < 0 || !used_[k]) continue;
      if (l0 + lm < 0 || l0 - lm >= rows_) continue;
      const double* qk = &q_[static_cast<std::size_t>(k) * rows_ * channels_];
      const double* hk = &t.h[t.start[p]];
      const int d_end = std::min(lm, std::max(l0, rows_ - 1 - l0));
      for (int d = 0; d <= d_end; ++d) {
        const int a = l0 - d, b = l0 + d;
        const double* qa =
            a >= 0 && a < rows_ ? qk + static_cast<std::size_t>(a) * channels_ : zeros_.data();
        const double* qb = d > 0 && b >= 0 && b < rows_
                               ? qk + static_cast<std::size_t>(b) * channels_
                               : zeros_.data();
        for (const ChannelGroup& gr : groups_) {
          const double hv = hk[3 * d + gr.harmonic];
          for (int c = gr.begin; c < gr.end; ++c) out[c] += hv * (qa[c] + qb[c]);
        }
      }
    }
  }

  static constexpr int kMaxChannels = 48;

 private:
  const RingGeometry& geo_;
  int channels_;
  std::vector<ChannelGroup> groups_;
  int row_lo_ = 0, rows_ = 0;
  std::vector<double> q_;  // (k * rows + row) * channels + c
  std::vector<char> used_;
  std::array<double, kMaxChannels> zeros_{};
};

const Vec3& torque_of(const PairItem& c) { return c.mdiff; }
const Vec3& torque_of(const WallItem& c) { return c.m; }

// The particles' channels (eq. 9-11, 16 kinetic, 17 gathered at the centres).
struct ParticleSlots {
  int rho = -1, lambda = -1;
  VecSlots p, l, spin;
  TenSlots k2, j;
};
// The contacts' channels (eq. 15, 16 contact part, 18, 19).
struct BranchSlots {
  TenSlots t, m;
};

// Gauss-Legendre points on [0, 1] along a branch or ray: one per kBranchStep of the support
// (at least 2): on the paper's bed 4 a branch, 2 a wall ray; against 256 probes the contact
// stress is within 1.1e-4 of its scale with these, 7.9e-4 with half as many
// (test_fields.cpp, FieldRing).
constexpr double kBranchStep = 1.0 / 16;
struct SegmentRule {
  std::vector<std::vector<double>> t, w;  // by point count, on [0, 1]
  SegmentRule() : t(17), w(17) {
    for (int n = 1; n <= 16; ++n) {
      gauss_legendre(n, t[n], w[n]);
      for (double& x : t[n]) x = 0.5 * (1 + x);
      for (double& x : w[n]) x *= 0.5;
    }
  }
  int points(double length, double support) const {
    return std::clamp(static_cast<int>(std::ceil(length / (kBranchStep * support))), 2, 16);
  }
};

void compute_ring_frame(const Engine& engine, const AveragingSettings& s, FieldFrame& f,
                        const std::function<bool()>& cancelled) {
  const SpatialKernel& g = engine.kernel();
  const Needs& need = engine.needs();
  const RingGeometry geo(g, s.grid, f.nr);
  const RingTable table = ring_table(g, geo, f.r, cancelled);
  if (cancelled()) throw FrameCancelled();
  const std::size_t points = f.nr * f.nz;
  const std::vector<Sample>& samples = engine.samples();

  // The z extent of what reaches the grid, for the lattices' rows.
  double z_lo = geo.z_max + geo.support, z_hi = geo.z_min - geo.support;
  auto extend = [&](const Vec3& x) {  // any end: a segment's inner points may reach
    const double z = std::clamp(x.z(), geo.z_min - geo.support, geo.z_max + geo.support);
    z_lo = std::min(z_lo, z);
    z_hi = std::max(z_hi, z);
  };
  for (const Sample& sm : samples) {
    for (std::size_t k = 0; k < sm.px.size(); ++k) extend(Vec3(sm.px[k], sm.py[k], sm.pz[k]));
    for (const PairItem& c : sm.pairs) {
      extend(c.xi);
      extend(c.xi + c.d);
    }
    for (const WallItem& c : sm.walls) {
      extend(c.xi);
      extend(c.xi + c.d);
    }
  }

  Sums zero;
  zero.clear();
  std::vector<Sums> sums(points, zero);
  // Each grid point's channel sums of a lattice, read into its Sums by read(ch, sums).
  auto gather_all = [&](const RingLattice& lattice, const auto& read) {
    const auto np = static_cast<std::int64_t>(points);
#pragma omp parallel for schedule(dynamic, 4)
    for (std::int64_t p = 0; p < np; ++p) {
      if (cancelled()) continue;
      std::array<double, RingLattice::kMaxChannels> ch;
      lattice.gather(table, static_cast<int>(p % f.nr), static_cast<int>(p / f.nr), ch.data());
      read(ch.data(), sums[p]);
    }
    if (cancelled()) throw FrameCancelled();
  };

  // Particles.
  {
    std::vector<ChannelGroup> groups;
    int n = 0;
    const ParticleSlots ps = place_channels(n, groups, [&](SlotCounter& c) {
      ParticleSlots a;
      a.rho = c.scalar();
      if (need.momentum) a.p = c.vec();
      if (need.kinetic) a.k2 = c.ten();
      if (need.rotation) {
        a.lambda = c.scalar();
        a.l = c.vec();
      }
      if (need.couple_kinetic) a.j = c.ten();
      if (need.spin) a.spin = c.vec();
      return a;
    });
    RingLattice lattice(geo, n, groups, z_lo, z_hi);
    for (const Sample& sm : samples) {
      const double ws = sm.weight;
      lattice.spread(
          sm.px.size(), [&](std::size_t k) { return Vec3(sm.px[k], sm.py[k], sm.pz[k]); },
          [&](std::size_t k, double c, double sn, double* ch) {
            const double m = ws * sm.mass[k];
            ch[ps.rho] = m;  // eq. 9
            Vec3 v = Vec3::Zero(), w = Vec3::Zero();
            if (need.momentum) {
              v = cyl(sm.v[k], c, sn);
              put_slots(ch, ps.p, m * v);  // eq. 10
              if (need.kinetic) put_slots(ch, ps.k2, m * v * v.transpose());
            }
            if (need.rotation) {
              const double in = ws * sm.inertia[k];
              w = cyl(sm.w[k], c, sn);
              ch[ps.lambda] = in;  // eq. 11
              put_slots(ch, ps.l, in * w);
              if (need.couple_kinetic) put_slots(ch, ps.j, in * v * w.transpose());  // eq. 16
            }
            if (need.spin) put_slots(ch, ps.spin, ws * cyl(sm.spin[k], c, sn));  // eq. 17
          },
          cancelled);
      if (cancelled()) throw FrameCancelled();
    }
    gather_all(lattice, [&](const double* ch, Sums& out) {
      out.rho = ch[ps.rho];
      if (need.momentum) out.p = get_slots(ch, ps.p);
      if (need.kinetic) out.k2 = get_slots(ch, ps.k2);
      if (need.rotation) {
        out.lambda = ch[ps.lambda];
        out.l = get_slots(ch, ps.l);
      }
      if (need.couple_kinetic) out.j = get_slots(ch, ps.j);
      if (need.spin) out.spin = get_slots(ch, ps.spin);
    });
  }

  // Branches (eq. 15, 16) and wall rays (eq. 18, 19), by Gauss-Legendre points along each.
  if (need.contact_stress || need.contact_couple) {
    std::vector<ChannelGroup> groups;
    int n = 0;
    auto make = [&](SlotCounter& c) {
      BranchSlots a;
      if (need.contact_stress) a.t = c.ten();
      if (need.contact_couple) a.m = c.ten();
      return a;
    };
    const BranchSlots pair_slots = place_channels(n, groups, make);
    const BranchSlots wall_slots = place_channels(n, groups, make);
    RingLattice lattice(geo, n, groups, z_lo, z_hi);
    const SegmentRule rule;
    // The segments of one kind: `nq` points each, segment k at x_k + t d_k.
    auto spread_segments = [&](const auto& items, const BranchSlots& slots, double ws,
                               double couple_factor) {
      int nq = 2;
      for (const auto& c : items) nq = std::max(nq, rule.points(2 * c.reach, geo.support));
      const std::vector<double>& qt = rule.t[nq];
      const std::vector<double>& qw = rule.w[nq];
      lattice.spread(
          items.size() * nq,
          [&](std::size_t id) {
            const auto& c = items[id / nq];
            return Vec3(c.xi + qt[id % nq] * c.d);
          },
          [&](std::size_t id, double cs, double sn, double* ch) {
            const auto& c = items[id / nq];
            const double w = ws * qw[id % nq];
            const Vec3 d = cyl(c.d, cs, sn);
            if (need.contact_stress) put_slots(ch, slots.t, w * d * cyl(c.f, cs, sn).transpose());
            if (need.contact_couple)
              put_slots(ch, slots.m,
                        (couple_factor * w) * d * cyl(torque_of(c), cs, sn).transpose());
          },
          cancelled);
      if (cancelled()) throw FrameCancelled();
    };
    for (const Sample& sm : samples) {
      spread_segments(sm.pairs, pair_slots, sm.weight, 0.5);  // 1/2 d (x) (m_ij - m_ji)
      spread_segments(sm.walls, wall_slots, sm.weight, 1.0);  // d^b (x) m^b
    }
    gather_all(lattice, [&](const double* ch, Sums& out) {
      if (need.contact_stress) {
        out.tc = get_slots(ch, pair_slots.t);
        out.tw = get_slots(ch, wall_slots.t);
      }
      if (need.contact_couple) {
        out.mc = get_slots(ch, pair_slots.m);
        out.mw = get_slots(ch, wall_slots.m);
      }
    });
  }

  for (std::size_t p = 0; p < points; ++p) accumulate(f, s.fields, p, finish(sums[p]), 1, 0, 1);
}

}  // namespace

FieldFrame compute_frame(const std::vector<WeightedSample>& samples, const AveragingSettings& s,
                         double density, double time, double discharge_time,
                         const std::atomic<bool>* cancel) {
  const auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
  if (!s.symmetric_two_point && s.azimuthal_samples < 0)
    throw std::invalid_argument("compute_frame: azimuthal_samples must be at least 0");
  FieldFrame f;
  f.time = time;
  f.discharge_time = discharge_time;
  f.r = s.grid.r();
  f.z = s.grid.z();
  f.nr = f.r.size();
  f.nz = f.z.size();
  f.present = s.fields;
  const FieldSelection& sel = s.fields;
  allocate(f, sel, f.nr * f.nz);
  const Engine engine(samples, s, density);
  if (!s.symmetric_two_point && s.azimuthal_samples == 0) {
    compute_ring_frame(engine, s, f, cancelled);
    totals(f, sel);
    return f;
  }

  // The azimuths theta_k and their bases; the paper's two points are exactly 0 and pi.
  const int na = s.symmetric_two_point ? 2 : s.azimuthal_samples;
  std::vector<double> cs(na), sn(na);
  for (int k = 0; k < na; ++k) {
    if ((k & 0xffff) == 0 && cancelled()) throw FrameCancelled();
    const double th = 2 * std::numbers::pi * k / na;
    cs[k] = k == 0 ? 1 : (2 * k == na ? -1 : std::cos(th));
    sn[k] = k == 0 || 2 * k == na ? 0 : std::sin(th);
  }
  const double weight = 1.0 / na;
  const auto points = static_cast<std::int64_t>(f.nr * f.nz);
#pragma omp parallel for schedule(dynamic, 1)
  for (std::int64_t p = 0; p < points; ++p) {
    if (cancelled()) continue;  // an OpenMP loop cannot be left: the rest is skipped
    const std::size_t iz = static_cast<std::size_t>(p) / f.nr,
                      ir = static_cast<std::size_t>(p) % f.nr;
    const double r = f.r[ir], z = f.z[iz];
    Sums sums;
    if (r == 0) {  // the probes coincide on the axis: one evaluation, every basis
      engine.sums_at(Vec3(0, 0, z), sums);
      const PointValues v = finish(sums);
      for (int k = 0; k < na && !cancelled(); ++k)
        accumulate(f, sel, static_cast<std::size_t>(p), v, cs[k], sn[k], weight);
    } else {
      for (int k = 0; k < na && !cancelled(); ++k) {
        engine.sums_at(Vec3(r * cs[k], r * sn[k], z), sums);
        accumulate(f, sel, static_cast<std::size_t>(p), finish(sums), cs[k], sn[k], weight);
      }
    }
  }
  if (cancelled()) throw FrameCancelled();
  totals(f, sel);
  return f;
}

PointFields compute_points(const std::vector<WeightedSample>& samples,
                           const std::vector<Vec3>& points, const AveragingSettings& s,
                           double density) {
  PointFields f;
  f.present = s.fields;
  const FieldSelection& sel = s.fields;
  allocate(f, sel, points.size());
  const Engine engine(samples, s, density);
  const auto n = static_cast<std::int64_t>(points.size());
#pragma omp parallel for schedule(dynamic, 16)
  for (std::int64_t p = 0; p < n; ++p) {
    Sums sums;
    engine.sums_at(points[static_cast<std::size_t>(p)], sums);
    accumulate(f, sel, static_cast<std::size_t>(p), finish(sums), 1.0, 0.0, 1.0);
  }
  totals(f, sel);
  return f;
}

std::vector<double> temporal_weights(const std::vector<double>& sample_times, double t,
                                     const AveragingSettings& s) {
  std::vector<double> w(sample_times.size(), 0);
  if (sample_times.empty()) return w;
  if (s.temporal_width == 0) {  // one instant: the nearest sample (the first of a tie)
    std::size_t best = 0;
    for (std::size_t k = 1; k < sample_times.size(); ++k)
      if (std::abs(sample_times[k] - t) < std::abs(sample_times[best] - t)) best = k;
    w[best] = 1;
    return w;
  }
  const TemporalKernel f(s.kernel, s.temporal_width);
  double sum = 0;
  for (std::size_t k = 0; k < sample_times.size(); ++k) {
    w[k] = f(sample_times[k] - t) * s.sample_interval;
    sum += w[k];
  }
  if (sum > 0)
    for (double& x : w) x /= sum;
  return w;
}

}  // namespace hopper
