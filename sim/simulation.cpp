#include "sim/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include <omp.h>

#include "sim/contact/contact_law.hpp"
#include "sim/pair_batch.hpp"
#include "sim/sources.hpp"

namespace hopper {

namespace {

// A particle faster than this has been shot out by a contact integrated with too large a step
// (free fall from 5000 d would be needed) [sqrt(g d)].
constexpr double kSpeedLimit = 100.0;
// How often the total energy is checked for growth [sqrt(d/g)].
constexpr double kEnergyCheckInterval = 0.1;

Vec3 to_vec(const Vec3Array& a) { return Vec3(a[0], a[1], a[2]); }

bool is_physical_state(const Scene& s) {
  const std::string& f = s.particles.file;
  return s.particles.physical_state ||
         (s.particles.kind == SourceKind::File && f.size() > 3 && f.substr(f.size() - 3) == ".h5");
}

Effects effects_for(const EffectsDef& on, const MaterialDef& m, double friction) {
  Effects e;
  e.normal = static_cast<int>(m.normal_model);
  e.friction = on.friction && friction > 0;
  e.normal_damping = on.normal_damping && m.normal_damping > 0;
  e.tangential_damping = on.tangential_damping && m.tangential_damping > 0 && e.friction;
  e.rolling = on.rolling_friction && m.rolling_friction > 0;
  return e;
}

}  // namespace

Simulation::Simulation(const Scene& scene, int threads)
    : material_(scene.material),
      pair_params_(make_contact_params(scene.material, scene.material.friction)),
      pair_fx_(effects_for(scene.effects, scene.material, scene.material.friction)),
      g_(to_vec(scene.gravity)),
      dt_(scene.time_step),
      removal_z_(scene.removal_z),
      threads_(std::max(1, threads)) {
  set_up_walls(scene);
  const std::vector<ParticleInit> init = initial_particles(scene);
  for (std::size_t k = 0; k < init.size(); ++k) {
    const ParticleInit& q = init[k];
    p_.add(q.id >= 0 ? q.id : static_cast<std::int64_t>(k), to_vec(q.position), to_vec(q.velocity),
           to_vec(q.angular_velocity), q.diameter / 2.0, scene.material.density);
  }
  r_min_ = std::numeric_limits<double>::infinity();
  for (double r : p_.radius) {
    r_min_ = std::min(r_min_, r);
    r_max_ = std::max(r_max_, r);
  }
  // The skin trades list length against rebuild frequency; a tenth of the largest diameter
  // is the usual choice for granular flow; measured here, 0.05-0.25 d were all within 6% of it
  // on the paper's hopper (bench/README.md).
  list_.skin = 0.2 * r_max_;
  const std::size_t nw = walls_.size();
  wall_hist_.assign(p_.size() * nw, ContactHistory{});
  wall_force_.assign(p_.size() * nw, ContactForce{});
  wall_touch_.assign(p_.size() * nw, 0);
  for (const Wall& w : walls_) {
    if (w.type == WallType::Bottom && w.bottom.orifice_radius > 0 &&
        w.bottom.orifice_radius < r_max_) {
      throw SourceError("the orifice (radius " + std::to_string(w.bottom.orifice_radius) +
                        ") is narrower than the largest particle (radius " +
                        std::to_string(r_max_) + "): nothing could pass it");
    }
  }
  rebuild();
  // A snapshot is a physical state and is continued as it is; a list or text file gives only
  // geometry, and the overlaps it holds are released gradually (sim/contact/contact_law.hpp).
  if (scene.particles.kind != SourceKind::Fill && !is_physical_state(scene)) mark_initial_overlaps();
  compute_forces();
  // Growth of the total energy by more than lifting every particle by one diameter (or giving
  // it unit speed, without gravity) is a blow-up: the model only dissipates, and the release of
  // initial overlaps adds far less.
  double mass = 0;
  for (double m : p_.mass) mass += m;
  energy_tolerance_ = mass * std::max(1.0, g_.norm());
  energy_floor_ = energies().total();
  next_energy_check_ = 1;
}

void Simulation::set_up_walls(const Scene& scene) {
  gravity_on_ = scene.effects.gravity && g_.squaredNorm() > 0;
  if (scene.effects.walls) {
    for (const WallDef& def : scene.walls) {
      walls_.push_back(make_wall(def));
      wall_params_.push_back(make_contact_params(scene.material, def.friction));
      wall_fx_.push_back(effects_for(scene.effects, scene.material, def.friction));
    }
  }
}

Simulation::Simulation(const Scene& scene, const SimulationState& s, int threads)
    : material_(scene.material),
      pair_params_(make_contact_params(scene.material, scene.material.friction)),
      pair_fx_(effects_for(scene.effects, scene.material, scene.material.friction)),
      g_(to_vec(scene.gravity)),
      dt_(scene.time_step),
      removal_z_(scene.removal_z),
      threads_(std::max(1, threads)) {
  set_up_walls(scene);
  const std::size_t n = s.id.size(), nw = walls_.size();
  const auto sized = [&](std::size_t got, std::size_t want, const char* what) {
    if (got != want) {
      throw std::invalid_argument(std::string("simulation state: ") + what + " has " +
                                  std::to_string(got) + " entries, expected " +
                                  std::to_string(want));
    }
  };
  for (const auto* a : {&s.x, &s.v, &s.w, &s.f, &s.t, &s.x_ref}) sized(a->size(), n, "a particle array");
  sized(s.radius.size(), n, "radius");
  sized(s.start.size(), n + 1, "the list's row starts");
  sized(s.history.size(), s.j.size(), "the list's histories");
  sized(s.touching.size(), s.j.size(), "the list's touching flags");
  sized(s.wall_history.size(), n * nw, "the wall histories");
  sized(s.wall_force.size(), n * nw, "the wall forces");
  sized(s.wall_touching.size(), n * nw, "the wall touching flags");
  sized(s.wall_near.size(), nw, "the wall candidate lists");
  if (!s.start.empty() && s.start.back() != s.j.size()) sized(s.start.back(), s.j.size(), "the list");
  for (std::size_t k = 0; k < n; ++k) {
    p_.add(s.id[k], s.x[k], s.v[k], s.w[k], s.radius[k], scene.material.density);
    p_.f[k] = s.f[k];
    p_.t[k] = s.t[k];
  }
  time_ = s.time;
  steps_ = s.steps;
  discharged_ = s.discharged;
  orifice_open_ = s.orifice_open;
  opened_at_ = s.opened_at;
  need_rebuild_ = s.need_rebuild;
  r_min_ = s.r_min;
  r_max_ = s.r_max;
  energy_floor_ = s.energy_floor;
  energy_tolerance_ = s.energy_tolerance;
  removed_energy_ = s.removed_energy;
  next_energy_check_ = s.next_energy_check;
  list_.skin = s.skin;
  list_.builds = s.builds;
  list_.start = s.start;
  list_.j = s.j;
  list_.history = s.history;
  list_.touching = s.touching;
  list_.x_ref = s.x_ref;
  // The last evaluation's slots are rewritten (or zeroed, for a contact that ends) before the
  // next gather reads them; a slot that is not touching is zero.
  list_.slot.assign(list_.j.size(), NeighborList::Slot{Vec3::Zero(), Vec3::Zero()});
  build_transpose(list_, n);
  wall_hist_ = s.wall_history;
  wall_force_ = s.wall_force;
  wall_touch_ = s.wall_touching;
  wall_near_ = s.wall_near;
}

SimulationState Simulation::state() const {
  SimulationState s;
  s.time = time_;
  s.steps = steps_;
  s.discharged = discharged_;
  s.orifice_open = orifice_open_;
  s.opened_at = opened_at_;
  s.need_rebuild = need_rebuild_;
  s.r_min = r_min_;
  s.r_max = r_max_;
  s.energy_floor = energy_floor_;
  s.energy_tolerance = energy_tolerance_;
  s.removed_energy = removed_energy_;
  s.next_energy_check = next_energy_check_;
  s.id = p_.id;
  s.x = p_.x;
  s.v = p_.v;
  s.w = p_.w;
  s.f = p_.f;
  s.t = p_.t;
  s.radius = p_.radius;
  s.skin = list_.skin;
  s.builds = list_.builds;
  s.start = list_.start;
  s.j = list_.j;
  s.history = list_.history;
  s.touching = list_.touching;
  s.x_ref = list_.x_ref;
  s.wall_history = wall_hist_;
  s.wall_force = wall_force_;
  s.wall_touching = wall_touch_;
  s.wall_near = wall_near_;
  return s;
}

void Simulation::open_orifice() {
  if (orifice_open_) return;
  orifice_open_ = true;
  opened_at_ = time_;
}

double Simulation::safe_time_step() const {
  const double r = std::isfinite(r_min_) ? r_min_ : 0.5;
  double dt = 0;
  dispatch_normal_model(pair_fx_.normal, [&]<class Normal>() {
    dt = Normal::safe_time_step(pair_params_, material_, r);
  });
  return dt;
}

void Simulation::rebuild() {
  // A position that is not a number would fail the removal test below and be counted as
  // discharged: it is a numerical failure instead.
  for (std::size_t i = 0; i < p_.size(); ++i) {
    if (p_.x[i].allFinite()) continue;
    std::ostringstream msg;
    msg.precision(6);
    msg << "numerical failure at time " << time_ << " (step " << steps_ << "): particle "
        << p_.id[i] << " has position (" << p_.x[i].x() << ", " << p_.x[i].y() << ", "
        << p_.x[i].z() << ")";
    append_advice(msg);
    throw NumericalFailure(msg.str());
  }
  const std::size_t nw = walls_.size();
  // What leaves the system takes its energy along; the energy check counts it as still there.
  const Vec3 g = gravity_on_ ? g_ : Vec3::Zero();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    if (p_.x[i].z() >= removal_z_) continue;
    removed_energy_ += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() +
                       0.5 / p_.inv_inertia[i] * p_.w[i].squaredNorm() - p_.mass[i] * g.dot(p_.x[i]);
  }
  RebuildResult r = rebuild_neighbor_list(p_, list_, removal_z_, threads_);
  discharged_ += r.removed;
  // The per-particle wall arrays follow the new storage order (into buffers kept between
  // builds, so a rebuild allocates nothing once sizes have settled).
  const std::size_t m = r.order.size();
  if (nw > 0) {
    wall_scratch_hist_.resize(m * nw);
    wall_scratch_force_.resize(m * nw);
    wall_scratch_touch_.resize(m * nw);
#pragma omp parallel for num_threads(threads_) schedule(static)
    for (std::size_t k = 0; k < m; ++k) {
      for (std::size_t w = 0; w < nw; ++w) {
        wall_scratch_hist_[k * nw + w] = wall_hist_[r.order[k] * nw + w];
        wall_scratch_force_[k * nw + w] = wall_force_[r.order[k] * nw + w];
        wall_scratch_touch_[k * nw + w] = wall_touch_[r.order[k] * nw + w];
      }
    }
    wall_hist_.swap(wall_scratch_hist_);
    wall_force_.swap(wall_scratch_force_);
    wall_touch_.swap(wall_scratch_touch_);
  }
  // The particles each wall can reach before the next build (sorted, so the wall kernels
  // visit them in storage order): flagged in parallel, listed in order.
  wall_near_.resize(nw);
  wall_scratch_touch_.resize(m * nw);
  std::uint8_t* near_flag = wall_scratch_touch_.data();
#pragma omp parallel for num_threads(threads_) schedule(static)
  for (std::size_t i = 0; i < m; ++i) {
    for (std::size_t w = 0; w < nw; ++w) {
      near_flag[i * nw + w] =
          (wall_touch_[i * nw + w] || walls_[w].near(p_.x[i], p_.radius[i], list_.skin)) ? 1 : 0;
    }
  }
  for (std::size_t w = 0; w < nw; ++w) {
    wall_near_[w].clear();
    for (std::size_t i = 0; i < m; ++i) {
      if (near_flag[i * nw + w]) wall_near_[w].push_back(static_cast<std::uint32_t>(i));
    }
  }
  // Entries whose history was carried over were touching at the last evaluation.
  const std::size_t entries = list_.entries();
#pragma omp parallel for num_threads(threads_) schedule(static)
  for (std::size_t k = 0; k < entries; ++k) {
    const ContactHistory& h = list_.history[k];
    if (h.any()) list_.touching[k] = 1;
  }
  need_rebuild_ = false;
}

void Simulation::mark_initial_overlaps() {
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = list_.start[i]; k < list_.start[i + 1]; ++k) {
      const std::uint32_t j = list_.j[k];
      const double sum = p_.radius[i] + p_.radius[j];
      const double delta = sum - (p_.x[i] - p_.x[j]).norm();
      const double r_star = p_.radius[i] * p_.radius[j] / sum;
      const double excess = delta - kInitialOverlapKept * r_star;
      if (delta > 0 && excess > 0) {
        list_.history[k].delta_ref = excess;
        list_.touching[k] = 1;
      }
    }
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      Vec3 nrm;
      double delta = 0;
      if (!walls_[w].touch(p_.x[i], p_.radius[i], orifice_open_, nrm, delta)) continue;
      const double excess = delta - kInitialOverlapKept * p_.radius[i];
      if (excess > 0) {
        wall_hist_[i * walls_.size() + w].delta_ref = excess;
        wall_touch_[i * walls_.size() + w] = 1;
      }
    }
  }
}

inline ContactGeometry Simulation::pair_geometry(std::size_t i, std::size_t j, const Vec3& n,
                                                 double dist) const {
  return pair_contact_geometry(n, dist, p_.radius[i], p_.radius[j], p_.mass[i], p_.mass[j],
                               Vec3(p_.v[i] - p_.v[j]), p_.w[i], p_.w[j]);
}

template <class F>
void Simulation::pair_kernel() {
  const std::size_t n = p_.size();
  const double dt = dt_;
  NeighborList& L = list_;
  if (batches_.size() < static_cast<std::size_t>(threads_)) batches_.resize(threads_);
  // Local views: the batch's stores cannot then make the compiler reload them.
  const Vec3* __restrict x = p_.x.data();
  const Vec3* __restrict v = p_.v.data();
  const Vec3* __restrict w = p_.w.data();
  const double* __restrict radius = p_.radius.data();
  const double* __restrict mass = p_.mass.data();
  ContactHistory* __restrict history = L.history.data();
  std::int64_t wi = -1, wj = -1;
#pragma omp parallel num_threads(threads_)
  {
    std::int64_t t_wi = -1, t_wj = -1;
    PairBatch& b = batches_[static_cast<std::size_t>(omp_get_thread_num())];
    b.count = 0;
    // The list's arrays as this thread's own pointers (a shared variable is reached through
    // a pointer that the batch's stores would make the compiler reload per entry).
    const std::uint32_t* __restrict nbr = L.j.data();
    std::uint8_t* __restrict touching = L.touching.data();
    // Phases 2 and 3 (sim/pair_batch.hpp): evaluate the batch, then write each result to its
    // entry and sum it into its row, in the row's order.
    const auto flush = [&] {
      b.evaluate<F>(pair_params_, dt);
      for (int c = 0; c < b.count; ++c) {
        const std::uint32_t k = b.entry[c], i = b.row[c];
        if (b.ok[c] == 0.0) [[unlikely]] {
          if (t_wi < 0) {  // the first in this thread's rows; reported after the step
            t_wi = i;
            t_wj = nbr[k];
          }
          continue;
        }
        const Vec3 f(b.fx[c], b.fy[c], b.fz[c]);
        double slots[PairBatch::kSlots];
        for (int h = 0; h < PairBatch::kSlots; ++h) slots[h] = b.hist[h][c];
        history[k].from_slots(slots);
        L.slot[L.in_pos[k]] = NeighborList::Slot{f, Vec3(b.tjx[c], b.tjy[c], b.tjz[c])};
        touching[k] = 1;
        p_.f[i] += f;
        p_.t[i] += Vec3(b.tix[c], b.tiy[c], b.tiz[c]);
      }
      b.count = 0;
    };
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 x_i = x[i];
      const double r_i = radius[i];
      // The row's contributions to i are summed by the scatter (the row belongs to this
      // iteration); j's side is gathered afterwards from the slots.
      p_.f[i] = Vec3::Zero();
      p_.t[i] = Vec3::Zero();
      // Phase 1: select the touching entries of the row, in as many pieces as the batch has
      // room for. Half the entries touch, at random: the selection is a conditional
      // increment, not a branch, and the inputs are copied for the selected entries only.
      std::uint32_t k = L.start[i];
      const std::uint32_t end = L.start[i + 1];
      while (k < end) {
        if (b.full()) flush();
        const auto room = static_cast<std::uint32_t>(PairBatch::kCapacity - b.count);
        const std::uint32_t stop = std::min<std::uint32_t>(end, k + room);
        int c = b.count;
        for (; k < stop; ++k) {
          const std::uint32_t j = nbr[k];
          const double sum = r_i + radius[j];
          const bool touch = (x_i - x[j]).squaredNorm() < sum * sum;
          b.entry[c] = k;
          c += touch ? 1 : 0;
          // The contact has just ended: one comparison (touching 1, touch 0), so that the
          // unpredictable `touch` is not a branch of its own.
          if (touching[k] > static_cast<std::uint8_t>(touch)) [[unlikely]] {
            touching[k] = 0;
            history[k] = ContactHistory{};
            L.slot[L.in_pos[k]] = NeighborList::Slot{Vec3::Zero(), Vec3::Zero()};
          }
        }
        for (int q = b.count; q < c; ++q) {
          const std::uint32_t e = b.entry[q], j = nbr[e];
          const Vec3 d = x_i - x[j];
          const Vec3 dv = v[i] - v[j];
          const Vec3& w_i = w[i];
          const Vec3& w_j = w[j];
          double slots[PairBatch::kSlots];
          history[e].to_slots(slots);
          for (int h = 0; h < PairBatch::kSlots; ++h) b.hist[h][q] = slots[h];
          b.dx[q] = d.x(), b.dy[q] = d.y(), b.dz[q] = d.z(), b.d2[q] = d.squaredNorm();
          b.ri[q] = r_i, b.rj[q] = radius[j], b.mi[q] = mass[i], b.mj[q] = mass[j];
          b.dvx[q] = dv.x(), b.dvy[q] = dv.y(), b.dvz[q] = dv.z();
          b.wix[q] = w_i.x(), b.wiy[q] = w_i.y(), b.wiz[q] = w_i.z();
          b.wjx[q] = w_j.x(), b.wjy[q] = w_j.y(), b.wjz[q] = w_j.z();
          b.row[q] = static_cast<std::uint32_t>(i);
        }
        b.count = c;
      }
    }
    flush();
#pragma omp critical
    {
      if (t_wi >= 0 && (wi < 0 || t_wi < wi)) {
        wi = t_wi;
        wj = t_wj;
      }
    }
  }
  if (wi >= 0 && worst_i_ < 0) {
    const auto a = static_cast<std::size_t>(wi), b = static_cast<std::size_t>(wj);
    const double dist = (p_.x[a] - p_.x[b]).norm();
    const double sum = p_.radius[a] + p_.radius[b];
    worst_overlap_ = dist > 1e-9 * sum ? (sum - dist) / std::min(p_.radius[a], p_.radius[b])
                                       : std::numeric_limits<double>::infinity();
    worst_i_ = wi;
    worst_j_ = wj;
  }
}

template <class F>
void Simulation::wall_kernel(std::size_t w) {
  const std::vector<std::uint32_t>& near = wall_near_[w];
  const std::size_t n = near.size(), nw = walls_.size();
  const double dt = dt_;
  const Wall& wall = walls_[w];
  const ContactParams& params = wall_params_[w];
  const bool open = orifice_open_;
  std::int64_t wi = -1;
#pragma omp parallel num_threads(threads_)
  {
    std::int64_t t_i = -1;
#pragma omp for schedule(static)
    for (std::size_t q = 0; q < n; ++q) {
      const std::size_t i = near[q];
      const std::size_t s = i * nw + w;
      Vec3 nrm;
      double delta = 0;
      const double ri = p_.radius[i];
      if (!wall.touch(p_.x[i], ri, open, nrm, delta)) {
        if (wall_touch_[s]) {
          wall_touch_[s] = 0;
          wall_hist_[s] = ContactHistory{};
          wall_force_[s] = ContactForce{};
        }
        continue;
      }
      if (!(delta - wall_hist_[s].delta_ref <= kOverlapLimit * ri)) [[unlikely]] {
        if (t_i < 0) t_i = static_cast<std::int64_t>(i);
        continue;
      }
      // The wall as a body of infinite mass and radius at rest (PHYSICS.md): R* = R_i, m* = m_i.
      ContactGeometry g;
      g.n = nrm;
      g.delta = delta;
      g.r_star = ri;
      g.m_star = p_.mass[i];
      g.arm_i = ri - 0.5 * delta;
      g.arm_j = 0;
      g.v_rel = p_.v[i] - g.arm_i * p_.w[i].cross(nrm);
      g.w_rel = p_.w[i];
      const ContactForce c = contact_force<F>(params, g, wall_hist_[s], dt);
      wall_force_[s] = c;
      wall_touch_[s] = 1;
      p_.f[i] += c.force;
      p_.t[i] += c.torque_i;
    }
#pragma omp critical
    {
      if (t_i >= 0 && (wi < 0 || t_i < wi)) wi = t_i;
    }
  }
  if (wi >= 0 && worst_i_ < 0) {
    const auto a = static_cast<std::size_t>(wi);
    Vec3 nrm;
    double delta = 0;
    wall.touch(p_.x[a], p_.radius[a], open, nrm, delta);
    worst_overlap_ = delta / p_.radius[a];
    worst_i_ = wi;
    worst_j_ = -1;
  }
}

void Simulation::gather() {
  const std::size_t n = p_.size();
  const NeighborList& L = list_;
#pragma omp parallel for num_threads(threads_) schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p_.f[i], t = p_.t[i];  // i's own row, summed by the pair kernel
    for (std::uint32_t q = L.in_start[i]; q < L.in_start[i + 1]; ++q) {
      f -= L.slot[q].force;  // zero for entries not touching
      t += L.slot[q].torque_j;
    }
    p_.f[i] = f;
    p_.t[i] = t;
  }
}

void Simulation::compute_forces() {
  worst_overlap_ = 0;
  worst_i_ = worst_j_ = -1;
  dispatch_effects(pair_fx_, [&]<class F>() { pair_kernel<F>(); });
  gather();
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    dispatch_effects(wall_fx_[w], [&]<class F>() { wall_kernel<F>(w); });
  }
}

void Simulation::refresh() {
  rebuild();
  compute_forces();
}

void Simulation::step() {
  const std::size_t n = p_.size();
  const double h = 0.5 * dt_;
  const Vec3 g = gravity_on_ ? g_ : Vec3::Zero();
  double max_disp2 = 0;
#pragma omp parallel for num_threads(threads_) schedule(static) reduction(max : max_disp2)
  for (std::size_t i = 0; i < n; ++i) {
    p_.v[i] += h * (p_.inv_mass[i] * p_.f[i] + g);
    p_.w[i] += (h * p_.inv_inertia[i]) * p_.t[i];
    p_.x[i] += dt_ * p_.v[i];
    const double d2 = (p_.x[i] - list_.x_ref[i]).squaredNorm();
    // std::max drops a NaN second argument: a NaN displacement counts as infinite instead.
    max_disp2 = std::max(max_disp2, d2 <= INFINITY ? d2 : INFINITY);
  }
  const double half_skin = 0.5 * list_.skin;
  // Particles below removal_z leave at the next rebuild: they are falling fast, so that is a
  // few steps later at most, and no rebuild is spent on them alone. A NaN displacement forces a
  // rebuild, which fails on it.
  if (need_rebuild_ || !(max_disp2 <= half_skin * half_skin)) rebuild();
  compute_forces();
  const std::size_t m = p_.size();
  double max_v2 = 0;
  int bad = 0;
#pragma omp parallel for num_threads(threads_) schedule(static) reduction(max : max_v2) reduction(| : bad)
  for (std::size_t i = 0; i < m; ++i) {
    p_.v[i] += h * (p_.inv_mass[i] * p_.f[i] + g);
    p_.w[i] += (h * p_.inv_inertia[i]) * p_.t[i];
    const double v2 = p_.v[i].squaredNorm() + p_.w[i].squaredNorm() * p_.radius[i] * p_.radius[i];
    bad |= (v2 <= kSpeedLimit * kSpeedLimit) ? 0 : 1;
    max_v2 = std::max(max_v2, v2);
  }
  time_ += dt_;
  ++steps_;
  if (bad || worst_i_ >= 0) check_health();
  if (steps_ >= next_energy_check_) {
    next_energy_check_ = steps_ + std::max<std::int64_t>(1, std::llround(kEnergyCheckInterval / dt_));
    check_energy();
  }
}

void Simulation::check_health() {
  std::ostringstream msg;
  msg.precision(6);
  msg << "numerical failure at time " << time_ << " (step " << steps_ << "): ";
  if (worst_i_ >= 0) {
    const auto i = static_cast<std::size_t>(worst_i_);
    msg << "particle " << p_.id[i];
    if (worst_j_ >= 0) {
      msg << " overlaps particle " << p_.id[static_cast<std::size_t>(worst_j_)];
    } else {
      msg << " overlaps a wall";
    }
    if (std::isinf(worst_overlap_)) {
      msg << " with coincident centres";
    } else {
      msg << " by " << worst_overlap_ << " of its radius";
    }
  } else {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double v2 = p_.v[i].squaredNorm() + p_.w[i].squaredNorm() * p_.radius[i] * p_.radius[i];
      if (!(v2 <= kSpeedLimit * kSpeedLimit)) {
        msg << "particle " << p_.id[i] << " at (" << p_.x[i].x() << ", " << p_.x[i].y() << ", "
            << p_.x[i].z() << ") moves at speed " << std::sqrt(v2);
        break;
      }
    }
  }
  append_advice(msg);
  throw NumericalFailure(msg.str());
}

const char* Simulation::time_step_rule() const {
  const char* rule = "";
  dispatch_normal_model(pair_fx_.normal, [&]<class Normal>() { rule = Normal::kTimeStepRule; });
  return rule;
}

void Simulation::append_advice(std::ostringstream& msg) const {
  const double safe = safe_time_step();
  if (dt_ > safe) {
    msg << ". The time step " << dt_ << " is too large for this material: use time_step <= "
        << safe << " (" << time_step_rule() << ", diameter "
        << 2.0 * r_min_ << ")";
  } else {
    msg << ". The time step " << dt_ << " is within the safe time step " << safe
        << ", so look at the initial state: coincident or deeply overlapping particles, or "
           "particles placed outside the walls";
  }
}

void Simulation::check_energy() {
  const Energies e = energies();
  const double total = e.total() + removed_energy_;
  if (!std::isfinite(total) || total > energy_floor_ + energy_tolerance_) {
    std::ostringstream msg;
    msg.precision(6);
    msg << "numerical failure at time " << time_ << " (step " << steps_
        << "): the total energy rose from " << energy_floor_ << " to " << total
        << " (no part of the model creates energy)";
    append_advice(msg);
    throw NumericalFailure(msg.str());
  }
  energy_floor_ = std::min(energy_floor_, total);
}

Vec3 Simulation::wall_force() const {
  Vec3 total = Vec3::Zero();
  for (const Vec3& f : wall_forces()) total += f;
  return total;
}

std::vector<Vec3> Simulation::wall_forces() const {
  const std::size_t nw = walls_.size();
  std::vector<Vec3> out(nw, Vec3::Zero());
  for (std::size_t s = 0; s < wall_force_.size(); ++s) {
    if (wall_touch_[s]) out[s % nw] -= wall_force_[s].force;  // the reaction on the wall
  }
  return out;
}

double Simulation::kinetic_energy_per_particle() const {
  if (p_.size() == 0) return 0;
  const Energies e = energies();
  return e.kinetic() / static_cast<double>(p_.size());
}

template <class Fn>
void Simulation::for_each_pair_contact(Fn&& fn) const {
  for (std::size_t i = 0; i < p_.size(); ++i) {
    for (std::uint32_t k = list_.start[i]; k < list_.start[i + 1]; ++k) {
      if (!list_.touching[k]) continue;
      const std::uint32_t j = list_.j[k];
      const Vec3 d = p_.x[i] - p_.x[j];
      const double dist = d.norm();
      if (dist >= p_.radius[i] + p_.radius[j] || dist == 0) continue;
      fn(i, std::size_t{j}, k, pair_geometry(i, j, d / dist, dist));
    }
  }
}

template <class Fn>
void Simulation::for_each_wall_contact(Fn&& fn) const {
  const std::size_t nw = walls_.size();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    for (std::size_t w = 0; w < nw; ++w) {
      const std::size_t s = i * nw + w;
      if (!wall_touch_[s]) continue;
      ContactGeometry g{};
      if (!walls_[w].touch(p_.x[i], p_.radius[i], orifice_open_, g.n, g.delta)) continue;
      g.r_star = p_.radius[i];
      g.m_star = p_.mass[i];
      g.arm_i = p_.radius[i] - 0.5 * g.delta;
      fn(i, w, s, g);
    }
  }
}

Energies Simulation::energies() const {
  Energies e;
  const Vec3 g = gravity_on_ ? g_ : Vec3::Zero();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    e.translational += 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
    e.rotational += 0.5 / p_.inv_inertia[i] * p_.w[i].squaredNorm();
    e.potential -= p_.mass[i] * g.dot(p_.x[i]);
  }
  dispatch_normal_model(pair_fx_.normal, [&]<class Normal>() {
    for_each_pair_contact(
        [&](std::size_t, std::size_t, std::uint32_t k, const ContactGeometry& c) {
          e.elastic += contact_energy<Normal>(pair_params_, c, list_.history[k], pair_fx_.friction);
        });
    for_each_wall_contact(
        [&](std::size_t, std::size_t w, std::size_t s, const ContactGeometry& c) {
          e.elastic += contact_energy<Normal>(wall_params_[w], c, wall_hist_[s],
                                              wall_fx_[w].friction);
        });
  });
  return e;
}

std::int64_t Simulation::contact_count() const {
  std::int64_t c = 0;
  for (std::uint8_t t : list_.touching) c += t;
  for (std::uint8_t t : wall_touch_) c += t;
  return c;
}

std::vector<ContactRecord> Simulation::contacts() const {
  std::vector<ContactRecord> out;
  for_each_pair_contact([&](std::size_t i, std::size_t j, std::uint32_t k,
                            const ContactGeometry& g) {
    const NeighborList::Slot& sl = list_.slot[list_.in_pos[k]];
    ContactRecord c;
    c.i = p_.id[i];
    c.j = p_.id[j];
    c.force = sl.force;
    c.normal_force = sl.force.dot(g.n) * g.n;
    c.torque_j = sl.torque_j;
    // torque_j = -arm_j n x f_t - m_r and torque_i = -arm_i n x f_t + m_r (contact_law.hpp).
    const Vec3 n_x_ft = g.n.cross(sl.force - c.normal_force);
    const Vec3 m_r = -(sl.torque_j + g.arm_j * n_x_ft);
    c.torque_i = -g.arm_i * n_x_ft + m_r;
    c.point = p_.x[i] - g.arm_i * g.n;
    out.push_back(c);
  });
  for_each_wall_contact([&](std::size_t i, std::size_t w, std::size_t s, const ContactGeometry& g) {
    ContactRecord c;
    c.i = p_.id[i];
    c.j = -1;
    c.wall = static_cast<int>(w);
    c.force = wall_force_[s].force;
    c.normal_force = wall_force_[s].normal * g.n;
    c.torque_i = wall_force_[s].torque_i;
    c.point = p_.x[i] - g.arm_i * g.n;
    out.push_back(c);
  });
  return out;
}

Snapshot Simulation::snapshot(bool with_contacts) const {
  Snapshot s;
  s.time = time_;
  s.discharge_time = discharge_time();
  s.step = steps_;
  s.id = p_.id;
  s.radius = p_.radius;
  s.position = p_.x;
  s.velocity = p_.v;
  s.angular_velocity = p_.w;
  s.has_contacts = with_contacts;
  if (with_contacts) s.contacts = contacts();
  return s;
}

std::uint64_t Simulation::state_hash() const {
  std::uint64_t h = 1469598103934665603ULL;
  auto mix = [&](const void* data, std::size_t bytes) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < bytes; ++k) {
      h ^= b[k];
      h *= 1099511628211ULL;
    }
  };
  mix(p_.id.data(), p_.id.size() * sizeof(std::int64_t));
  mix(p_.x.data(), p_.x.size() * sizeof(Vec3));
  mix(p_.v.data(), p_.v.size() * sizeof(Vec3));
  mix(p_.w.data(), p_.w.size() * sizeof(Vec3));
  for (std::size_t k = 0; k < list_.entries(); ++k)
    if (list_.touching[k]) mix(&list_.history[k], sizeof(ContactHistory));
  for (std::size_t s = 0; s < wall_hist_.size(); ++s)
    if (wall_touch_[s]) mix(&wall_hist_[s], sizeof(ContactHistory));
  return h;
}

}  // namespace hopper
