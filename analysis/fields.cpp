#include "analysis/fields.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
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

  std::vector<Vec3> pair_mid, wall_mid;
  for (const ContactRecord& c : snap.contacts) {
    const Vec3& xi = snap.position[index(c.i)];
    if (c.j >= 0) {
      const Vec3 d = snap.position[index(c.j)] - xi;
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

}  // namespace

FieldFrame compute_frame(const std::vector<WeightedSample>& samples, const AveragingSettings& s,
                         double density, double time, double discharge_time,
                         const std::atomic<bool>* cancel) {
  const auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
  if (!s.symmetric_two_point && s.azimuthal_samples < 1)
    throw std::invalid_argument("compute_frame: azimuthal_samples must be at least 1");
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
