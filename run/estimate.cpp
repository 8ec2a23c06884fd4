#include "run/estimate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>
#include <utility>

#include "analysis/averager.hpp"
#include "analysis/discharge.hpp"
#include "analysis/kernels.hpp"
#include "render/run_renders.hpp"
#include "run/disk_budget.hpp"
#include "run/stage_runner.hpp"
#include "sim/sources.hpp"

namespace hopper {

namespace {

constexpr double kPi = std::numbers::pi;

// The model's constants (see the header). Measured on the bundled presets' runs
// (bench/results/estimate-*.md): a settled bed's packing fraction, the time a fill takes to come
// to rest after its fall, the time a discharge's kinetic-energy condition needs after the flow has
// stopped, the angle of the stagnant zone a flat bottom keeps, and the contacts per particle of a
// packing (pairs and walls).
constexpr double kPackingFraction = 0.60;  // measured 0.587 (small), 0.598 (paper)
// fill + settle: small 15.8 (fill 2, fall 9.1), paper 24.05 (fill 5, fall 14.0)
constexpr double kSettleTime = 4.9;           // [sqrt(d/g)]
constexpr double kEmptyTail = 4.0;            // [sqrt(d/g)]
constexpr double kReposeTangent = 0.62;       // tan 32 degrees (small: 91 left, 105 modelled)
constexpr double kContactsPerParticle = 2.9;  // a settled bed (bench: 2.5 pairs) and walls
// What a run's snapshots hold on average, the fill's falling ones included (the paper's first
// 52 time units: 1.7; small: 2.1); the expected reading's contact bytes.
constexpr double kContactsPerParticleRun = 2.0;
// Measured rates over Beverloo's (C = 0.58, k = 1.5): small 10.15 / 10.3, paper 89.3 / 102.4.
constexpr double kBeverlooFactor = 0.93;
// The first particle is counted discharged this share of the free fall to removal_z after the
// opening (small: 2.3 against 3.2).
constexpr double kLagShare = 0.73;

// Record sizes (io/snapshot_h5.cpp: id int64, radius, position, velocity, angular velocity;
// contacts: i, j int64, wall int32, force, normal_force, torque_i, torque_j, point), fields.h5
// (density 1, velocity, angular velocity, spin supply 3 each, stress and couple stress with
// their three parts 9 each), a series.csv row, the HDF5 group overheads.
constexpr double kParticleRecord = 8 + 8 + 3 * 24;
constexpr double kContactRecord = 8 + 8 + 4 + 5 * 24;
constexpr double kSnapshotOverhead = 6000;
constexpr double kFrameOverhead = 8000;
constexpr double kSeriesRow = 130;                    // small: 534,775 bytes for 4,161 rows
constexpr double kSnapshotInMemory = 8 + 8 + 3 * 24;  // Snapshot: id, radius, 3 Vec3
constexpr double kContactInMemory = 144;              // ContactRecord
// A checkpoint: the particles' state and their neighbour entries with histories (paper at t = 50:
// 35.6 MB for 21,600; small at its end: 58 kB for 91 rattlers), and the averaging's pending
// samples (each as a snapshot with contacts).
constexpr double kCheckpointPerParticle = 1600;

double doubles_per_point(const FieldSelection& f) {
  double n = 0;
  if (f.density) n += 1;
  if (f.velocity) n += 3;
  if (f.angular_velocity) n += 3;
  if (f.spin_supply) n += 3;
  if (f.stress) n += 36;
  if (f.couple_stress) n += 36;
  return n;
}

double particle_count(const Scene& s) {
  if (s.particles.kind == SourceKind::Fill) return static_cast<double>(s.particles.fill.count);
  return static_cast<double>(s.particles.list.size());
}

// <d^3> of the scene's particles [d^3].
double mean_cube_diameter(const Scene& s) {
  if (s.particles.kind == SourceKind::Fill) {
    const double a = s.particles.fill.diameter_min, b = s.particles.fill.diameter_max;
    if (!(b > a)) return a * a * a;
    return (std::pow(b, 4) - std::pow(a, 4)) / (4 * (b - a));
  }
  if (s.particles.list.empty()) return 1;
  double sum = 0;
  for (const ParticleInit& p : s.particles.list) sum += p.diameter * p.diameter * p.diameter;
  return sum / static_cast<double>(s.particles.list.size());
}

// The grid's point count along r and z, from its extent (never built).
double axis_points(double extent, double spacing) {
  if (!(spacing > 0) || !(extent >= 0)) return 1;
  return std::floor(extent / spacing + 1e-9) + 1;
}

// How the particle count goes during the run (the expected reading): N0 until `lag` after the
// opening, then down at `rate` to `floor`.
struct Drain {
  double n0 = 0, rate = 0, floor = 0, lag = 0;
  double at(double since_opening) const {
    if (!(rate > 0) || since_opening <= lag) return n0;
    return std::max(floor, n0 - rate * (since_opening - lag));
  }
  // The integral of at() over [a, b].
  double integral(double a, double b) const {
    if (b <= a) return 0;
    if (!(rate > 0)) return n0 * (b - a);
    const double t_floor = lag + (n0 - floor) / rate;  // when the flow stops
    const auto F = [&](double t) {                     // the integral from 0 to t
      if (t <= lag) return n0 * t;
      const double flowing = std::min(t, t_floor) - lag;
      double v = n0 * lag + n0 * flowing - 0.5 * rate * flowing * flowing;
      if (t > t_floor) v += floor * (t - t_floor);
      return v;
    };
    return F(b) - F(a);
  }
  // When the flow stops, after the opening.
  double empty_after() const { return rate > 0 ? lag + (n0 - floor) / rate : INFINITY; }
};

// The mean over the grid's points (r, z) of the volume of the kernel's support ball at the
// point that lies inside the bed (a cylinder of radius R from z = 0 to `bed_top`), each point
// weighted by its probes (`azimuths` off the axis, one on it). Sampled: at most 32 x 32 points
// of the grid and a lattice of points in the ball.
double reach_volume(const FieldGrid& g, double azimuths, double support, double R, double bed_top) {
  static const std::vector<std::array<double, 3>> ball = [] {
    std::vector<std::array<double, 3>> pts;
    const int n = 7;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          const double x = (i + 0.5) / n * 2 - 1, y = (j + 0.5) / n * 2 - 1,
                       z = (k + 0.5) / n * 2 - 1;
          if (x * x + y * y + z * z <= 1) pts.push_back({x, y, z});
        }
    return pts;
  }();
  const double ball_volume = 4.0 / 3.0 * kPi * support * support * support;
  if (!(bed_top > 0)) return 0;
  const double nr = axis_points(g.r_max, g.spacing), nz = axis_points(g.z_max - g.z_min, g.spacing);
  const int sr = static_cast<int>(std::min(nr, 32.0)), sz = static_cast<int>(std::min(nz, 32.0));
  double weighted = 0, weights = 0;
  for (int a = 0; a < sr; ++a) {
    const double ir = sr == 1 ? 0 : std::round(a * (nr - 1) / (sr - 1));
    const double r = ir * g.spacing;
    const double w = ir == 0 ? 1 : azimuths;
    for (int b = 0; b < sz; ++b) {
      const double iz = sz == 1 ? 0 : std::round(b * (nz - 1) / (sz - 1));
      const double z = g.z_min + iz * g.spacing;
      int inside = 0;
      for (const auto& p : ball) {
        const double x = r + support * p[0], y = support * p[1], zz = z + support * p[2];
        if (x * x + y * y <= R * R && zz >= 0 && zz <= bed_top) ++inside;
      }
      weighted += w * ball_volume * inside / static_cast<double>(ball.size());
      weights += w;
    }
  }
  return weights > 0 ? weighted / weights : 0;
}

struct Model {
  Model(const Scene& scene, const CostRates& r) : s(scene), rates(r) {}
  const Scene& s;
  const CostRates& rates;
  double n0 = 0, v_mean = 0, n_density = 0;  // particles, mean volume, number density in a bed
  double R = 0;                              // hopper radius (0: no hopper)
  double beverloo = 0;                       // particles per time unit (0: none predicted)
  double stagnant = 0;                       // particles a flat bottom keeps
  double contacts_per_particle = kContactsPerParticle;
  double support = 0;  // of the spatial kernel [d]
  double grid_points = 0, azimuths = 0, samples_per_frame = 0;
  double grid_points_probes = 0;  // probes of one frame: the azimuths of each point off the axis
  bool light = false;             // no contact field
  bool ring = false;              // the continuous azimuthal average (ring kernels)
  double ring_nodes = 1;          // (support / lattice spacing)^2 / 4096
  // Grid points within the kernel's reach of a bed of n particles (all of them without a hopper).
  double ring_points(double n) const {
    const FieldGrid& g = s.averaging.grid;
    const double nr = axis_points(g.r_max, g.spacing),
                 nz = axis_points(g.z_max - g.z_min, g.spacing);
    if (!(R > 0)) return nr * nz;
    const double r_in = std::min(nr, std::floor((R + support) / g.spacing) + 1);
    const double z_lo = std::max(g.z_min, -support), z_hi = std::min(g.z_max, bed_top(n) + support);
    const double z_in = z_hi >= z_lo ? std::min(nz, std::floor((z_hi - z_lo) / g.spacing) + 1) : 0;
    return r_in * z_in;
  }

  // The bed's top for n particles (0 without a hopper: unknown region).
  double bed_top(double n) const {
    if (!(R > 0)) return 0;
    return n * v_mean / (kPackingFraction * kPi * R * R);
  }
  // Particles within reach of a probe, mean over the grid, with n in the hopper (n rounded to
  // 1 % of the start's, so that many frames cost the estimate a few evaluations).
  mutable std::map<long, double> reach_cache;
  double reach(double n) const {
    if (!(n > 0)) return 0;
    if (!(R > 0)) {
      return std::min(n, n_density * 4.0 / 3.0 * kPi * support * support * support);
    }
    const long key = std::lround(100 * n / std::max(n0, 1.0));
    auto it = reach_cache.find(key);
    if (it == reach_cache.end()) {
      const double nq = static_cast<double>(key) * std::max(n0, 1.0) / 100;
      it = reach_cache
               .emplace(key, std::min(nq, n_density * reach_volume(s.averaging.grid, azimuths,
                                                                   support, R, bed_top(nq))))
               .first;
    }
    return it->second;
  }
};

struct StagePlan {
  double length = 0;  // [sqrt(d/g)]
  bool open = false;  // the orifice is open during it
};

// The stages' lengths, expected or bound, and the drain of the expected reading.
std::vector<StagePlan> plan_stages(const Model& m, bool bound, Drain& drain) {
  std::vector<StagePlan> out;
  bool open = false;
  double since_opening = 0;
  for (const StageDef& st : m.s.stages) {
    if (st.open_orifice) open = true;
    StagePlan p;
    p.open = open;
    if (st.duration) {
      p.length = *st.duration;
    } else if (bound) {
      p.length = planned_length(st);
    } else {
      double modelled = 0;
      if (open && m.stagnant >= 1) {
        // A flat bottom keeps a ring of particles whose rattling holds the kinetic energy
        // above the threshold: the small preset's discharge ran to its max_duration (91 left).
        modelled = planned_length(st);
      } else if (open && drain.rate > 0) {
        modelled = std::max(0.0, drain.empty_after() - since_opening) + kEmptyTail;
      } else if (open) {
        modelled = kEmptyTail;  // no flow predicted: the bed is at rest already
      } else {
        // A fill falls through its region, then comes to rest.
        double fall = 0;
        if (m.s.particles.kind == SourceKind::Fill && m.s.hopper) {
          fall = std::sqrt(2 * fill_height(m.s.particles.fill, m.s.hopper->diameter));
        }
        modelled = fall + kSettleTime;
      }
      p.length = std::clamp(modelled, st.min_duration.value_or(0.0), planned_length(st));
    }
    if (open) since_opening += p.length;
    out.push_back(p);
  }
  return out;
}

CostCase run_case(const Model& m, bool bound) {
  const Scene& s = m.s;
  const CostRates& r = m.rates;
  CostCase c;
  Drain drain;
  drain.n0 = m.n0;
  if (!bound && m.R > 0 && m.beverloo > 0) {
    drain.rate = m.beverloo * kBeverlooFactor;
    drain.floor = std::min(m.n0, m.stagnant);
    // A particle counts as discharged once it falls below removal_z.
    drain.lag = kLagShare * std::sqrt(2 * std::max(0.0, -s.removal_z));
  }
  const std::vector<StagePlan> stages = plan_stages(m, bound, drain);
  const double dt = s.time_step;
  // Particle-steps and the discharge clock.
  double t = 0, opened_at = -1;
  const bool later = opens_later(s);
  for (const StagePlan& p : stages) {
    if (p.open && opened_at < 0) opened_at = t;
    const double a = opened_at >= 0 ? t - opened_at : -1;
    if (a >= 0) {
      c.particle_steps += drain.integral(a, a + p.length) / dt;
    } else {
      c.particle_steps += m.n0 * p.length / dt;
    }
    t += p.length;
  }
  c.simulated_time = t;
  c.steps = std::ceil(t / dt - 1e-9);
  c.discharge_time = later ? (opened_at >= 0 ? t - opened_at : 0) : t;
  const double offset = later ? (opened_at >= 0 ? opened_at : t) : 0;  // discharge 0 in sim time
  // Particles at discharge time T (the expected drain counts from the opening).
  const auto particles_at = [&](double T) {
    if (opened_at < 0) return m.n0;
    return drain.at(T + offset - opened_at);
  };
  c.particles_end = particles_at(c.discharge_time);

  // The averaging: the frames whose window has a sample before the end.
  const AveragingSettings& av = s.averaging;
  if (av.wants_frames() && (!later || opened_at >= 0)) {
    SamplePlan plan(av, c.discharge_time);
    const double count = static_cast<double>(plan.frames());
    const double h = plan.half_count() * plan.interval();
    // Listed frames past the end with no sample are skipped (frames of every stop at the end).
    const double probes = m.samples_per_frame * m.grid_points_probes;
    // A frame's visits and probes (their meaning for the ring kernels: CostCase).
    const auto frame_cost = [&](double T) -> std::pair<double, double> {
      const double n = particles_at(std::min(T, c.discharge_time));
      if (m.ring) return {m.samples_per_frame * n, m.ring_points(n) * m.ring_nodes};
      return {probes * m.reach(n), probes};
    };
    const auto add = [&](double weight, double T) {
      const auto [visits, frame_probes] = frame_cost(T);
      c.averaging_visits += weight * visits;
      c.averaging_probes += weight * frame_probes;
    };
    if (count <= 2000) {
      for (const double T : plan.frame_times()) {
        if (T - h > c.discharge_time + 1e-9) continue;
        c.frames += 1;
        add(1, T);
      }
    } else {
      // Many frames (every): the reach at a few times, the frames in between alike.
      const int parts = 50;
      for (int k = 0; k < parts; ++k) add(count / parts, c.discharge_time * (k + 0.5) / parts);
      c.frames = count;
    }
  }
  if (m.ring) {
    c.averaging_s =
        (c.averaging_visits / r.ring_particles_per_s + c.averaging_probes / r.ring_points_per_s) *
        (m.light ? r.ring_light : 1.0);
  } else {
    c.averaging_s = (c.averaging_visits / r.averaging_visits_per_s +
                     c.averaging_probes / r.averaging_probes_per_s) *
                    (m.light ? r.averaging_light : 1.0);
  }

  // Snapshots: every snapshot_interval of simulation time from 0, the last step, one at each
  // render time; their particles follow the drain.
  const OutputDef& o = s.output;
  const double contacts = m.contacts_per_particle;
  const double stored_contacts = bound ? contacts : kContactsPerParticleRun;
  double snapshot_particles = 0;
  // Whether simulation time x is on the regular snapshots' grid (within half a step).
  const auto on_grid = [&](double x) {
    if (!(o.snapshot_interval > 0)) return false;
    const double q = std::round(x / o.snapshot_interval);
    return std::abs(q * o.snapshot_interval - x) <= 0.5 * dt * (1 + 1e-6);
  };
  if (o.snapshot_interval > 0) {
    const double regular = std::floor(t / o.snapshot_interval + 1e-9) + 1;
    const double last = on_grid(t) ? 0 : 1;  // the last step's, unless it is a regular one
    c.snapshots += regular + last;
    // The mean particle count over the run, at each regular snapshot, plus the last.
    const double mean_n = t > 0 ? c.particle_steps * dt / t : m.n0;
    snapshot_particles += regular * mean_n + last * c.particles_end;
  }
  const RenderDef& rd = s.render;
  std::vector<double> render_times;
  for (double T : rd.times) {
    if (T <= c.discharge_time + 1e-9) render_times.push_back(T);
  }
  for (double T : render_times) {
    // A render time's snapshot (with contacts) is a regular one when that carries contacts.
    if (o.contacts && on_grid(T + offset)) continue;
    c.snapshots += 1;
    snapshot_particles += particles_at(T);
  }
  c.snapshot_bytes = snapshot_particles * kParticleRecord + c.snapshots * kSnapshotOverhead;
  const bool render_contacts = !render_times.empty();
  if (o.contacts || render_contacts) {
    // Regular snapshots carry contacts with output.contacts; those of render times always do.
    double with_contacts = 0;
    for (double T : render_times) with_contacts += particles_at(T);
    if (o.contacts) with_contacts = snapshot_particles;
    c.contact_bytes = with_contacts * stored_contacts * kContactRecord;
  }
  const double points = m.grid_points;
  const double frame_bytes = points * doubles_per_point(av.fields) * 8 + kFrameOverhead;
  c.fields_bytes = c.frames > 0 ? c.frames * frame_bytes + 4096 : 0;
  c.series_bytes =
      (std::floor(t / o.series_interval) + 2 + static_cast<double>(stages.size())) * kSeriesRow;

  // Renders: at each render time its particle kinds, weighting_function, particles and
  // contacts VTU; with a frame at that time its field kinds and fields VTU.
  const double pixels = static_cast<double>(rd.width) * rd.height;
  const double section = m.R > 0 ? std::min(1.0, 2.0 / (kPi * m.R)) : 0.1;
  int particle_kinds = 0, field_kinds = 0;
  bool weighting = false;
  for (const std::string& k : rd.images) {
    if (k == "weighting_function") {
      weighting = true;
    } else if (is_particle_kind(k)) {
      ++particle_kinds;
    } else {
      ++field_kinds;
    }
  }
  const auto has_frame = [&](double T) {
    if (!av.wants_frames()) return false;
    for (double x : av.times)
      if (std::abs(x - T) < 1e-9) return true;
    if (av.every > 0) {
      const double q = std::round(T / av.every);
      return std::abs(q * av.every - T) < 1e-9;
    }
    return false;
  };
  for (double T : render_times) {
    const double n = particles_at(T);
    const double image_s = r.image_seconds + pixels * r.image_seconds_per_pixel;
    c.images += particle_kinds + (weighting ? 1 : 0);
    c.rendering_s += particle_kinds * (image_s + n * section * r.image_seconds_per_particle) +
                     (weighting ? image_s : 0);
    c.vtus += 2;
    c.rendering_s += n * r.vtu_seconds_per_particle + n * contacts * r.vtu_seconds_per_contact;
    c.vtu_bytes += n * r.vtu_bytes_per_particle + n * contacts * r.vtu_bytes_per_contact;
    if (has_frame(T)) {
      c.images += field_kinds;
      c.rendering_s += field_kinds * image_s;
      c.vtus += 1;
      c.rendering_s += points * r.vtu_seconds_per_point;
      c.vtu_bytes += points * doubles_per_point(av.fields) * r.vtu_bytes_per_point;
    }
  }
  c.image_bytes = c.images * (r.png_bytes + pixels * r.png_bytes_per_pixel);

  // The checkpoint: one file, rewritten every checkpoint_interval.
  // Its largest holds the samples of an open window (the bound's size, and what a stop in a
  // window writes); the one left at the end of the expected run holds the particles left, its
  // windows closed.
  const double pending = av.wants_frames() ? m.samples_per_frame : 0;
  const double one_checkpoint = m.n0 * kCheckpointPerParticle +
                                pending * m.n0 * (kParticleRecord + contacts * kContactRecord);
  c.checkpoint_bytes = bound ? one_checkpoint : c.particles_end * kCheckpointPerParticle;
  const double checkpoints = std::floor(t / std::max(o.checkpoint_interval, dt)) + 1;

  c.output_bytes = c.snapshot_bytes + c.contact_bytes + c.fields_bytes + c.image_bytes +
                   c.vtu_bytes + c.series_bytes + c.checkpoint_bytes;
  const double written =
      c.snapshot_bytes + c.contact_bytes + c.fields_bytes + checkpoints * one_checkpoint;
  c.writing_s = written / r.write_bytes_per_s;
  c.simulation_s = c.particle_steps / r.particle_steps_per_s + c.steps * r.step_seconds;
  c.fill_s = s.particles.kind == SourceKind::Fill ? m.n0 / r.fill_particles_per_s : 0;
  c.total_s = c.simulation_s + c.fill_s + c.averaging_s + c.rendering_s + c.writing_s;

  // Peak memory: the process, the simulation, the samples the averaging holds (its queue, the
  // window being filled, the checkpoint's copies are the same objects) with their cell grids,
  // a frame and its copy for the render thread, the render thread's snapshots and canvas.
  const double snapshot_mem = m.n0 * kSnapshotInMemory +
                              (av.fields.needs_contacts() ? m.n0 * contacts * kContactInMemory : 0);
  // (small: 223 MB estimated 230; the paper's first 52 time units: 393 MB, estimated 482)
  double mem = r.process_bytes + m.n0 * r.sim_bytes_per_particle;
  if (av.wants_frames()) {
    mem += (m.samples_per_frame + 1) * snapshot_mem;
    mem += 2 * points * doubles_per_point(av.fields) * 8;
  }
  if (!render_times.empty()) {
    mem += (m.n0 * kSnapshotInMemory + m.n0 * contacts * kContactInMemory) + 12 * pixels;
  }
  c.peak_memory_bytes = mem;
  return c;
}

std::string key_of_particles(const Scene& s) {
  switch (s.particles.kind) {
    case SourceKind::Fill:
      return "particles.fill.count";
    case SourceKind::List:
      return "particles.list";
    case SourceKind::File:
      return "particles.file";
  }
  return "particles";
}

// The key that drives a part the most: each candidate's factor over a reference value (the
// small preset's), the largest.
std::string pick(const std::vector<std::pair<std::string, double>>& factors) {
  std::string best;
  double most = -INFINITY;
  for (const auto& [key, f] : factors) {
    if (f > most) {
      most = f;
      best = key;
    }
  }
  return best;
}

std::string stage_key(const Scene& s) {
  std::size_t longest = 0;
  double len = -1;
  for (std::size_t k = 0; k < s.stages.size(); ++k) {
    if (planned_length(s.stages[k]) > len) {
      len = planned_length(s.stages[k]);
      longest = k;
    }
  }
  if (s.stages.empty()) return "stages";
  return "stages." + std::to_string(longest) +
         (s.stages[longest].duration ? ".duration" : ".max_duration");
}

std::string averaging_key(const Scene& s, const CostEstimate& e) {
  const AveragingSettings& a = s.averaging;
  const double frames_every =
      a.every > 0 ? e.bound.frames - static_cast<double>(a.times.size()) : 0;
  const double dt_factor = 0.5 / a.sample_interval, width_factor = a.temporal_width / 4;
  return pick({{"averaging.azimuthal_samples", e.azimuths / 16},
               {"averaging.times", static_cast<double>(a.times.size()) / 4},
               {"averaging.every", frames_every / 4},
               {"averaging.sample_interval", dt_factor},
               {"averaging.temporal_width", width_factor},
               {"averaging.grid.spacing", (0.5 / a.grid.spacing) * (0.5 / a.grid.spacing)},
               {"averaging.spatial_width", std::pow(a.spatial_width / 4, 3)},
               {key_of_particles(s), e.particles / 24000}});
}

std::string render_key(const Scene& s) {
  const RenderDef& r = s.render;
  return pick({{"render.times", static_cast<double>(r.times.size()) / 4},
               {"render.width", static_cast<double>(r.width) * r.height / (1024.0 * 768)},
               {key_of_particles(s), particle_count(s) / 24000}});
}

}  // namespace

CostRates default_rates() {
  // bench/results/estimate-20261213.md: hopper bench and runs of both presets on this machine
  // (2 cores), 2 threads.
  CostRates r;
  r.threads = 2;
  // hopper bench, 2 threads, quiet: 14.9 M (engine alone); a whole run with its outputs ~12 M.
  r.particle_steps_per_s = 12.0e6;
  r.step_seconds = 15e-6;
  // hopper bench --averaging, 1 thread (bench/results/averaging-20261212-1800.md): small 2.02 s
  // (175 k probe-samples, 2.66 M visits), paper 78 s (1.32 M, 197 M): 6.1 us a probe-sample,
  // 0.355 us a visit; x 1.8 on 2 threads. Density alone: 0.03 of all fields.
  r.averaging_visits_per_s = 1.8 / 0.355e-6;
  r.averaging_probes_per_s = 1.8 / 6.1e-6;
  r.averaging_light = 0.03;
  // The continuous average (bench/results/averaging-fast-20261222-1329.md), hopper bench
  // --averaging, 1 thread, paper: all fields 2.09 s (408 k particle-samples, 2,331 grid points
  // in reach), density alone 0.40 s; split as ~0.8 s gathering (with the ring table) and the
  // rest spreading: 3.2 us a particle-sample, 0.34 ms a grid point; x 1.8 on 2 threads. (The
  // small preset's 0.56 s is about twice what this gives: its fixed costs weigh more.)
  r.ring_particles_per_s = 1.8 / 3.2e-6;
  r.ring_points_per_s = 1.8 / 3.4e-4;
  r.ring_light = 0.19;
  // bench/render.sh (paper, 1024 x 768, load 5.8): contours 0.08-0.09 s, particles 0.14 s
  // (1,536 in the section); 512^2 .. 4096^2 images of 1,000 spheres under load 5: 2.65e-7 s a
  // pixel. The render figures are those of the shared machine (a stop waits for one image).
  r.image_seconds = 0.02;
  r.image_seconds_per_pixel = 2.65e-7;
  r.image_seconds_per_particle = 2.6e-5;
  r.vtu_seconds_per_particle = 4.2e-6;  // 0.10 s for 24,000
  r.vtu_seconds_per_contact = 7.0e-6;   // 0.44 s for 62,391
  r.vtu_seconds_per_point = 1.4e-5;     // 0.07 s for 5,061
  r.write_bytes_per_s = 500e6;
  r.fill_particles_per_s = 250e3;
  // Sizes in the small preset's run directory and 512^2 .. 4096^2 images.
  r.png_bytes = 15000;
  r.png_bytes_per_pixel = 0.03;
  r.vtu_bytes_per_particle = 110;  // particles_10.vtu: 272 kB
  r.vtu_bytes_per_contact = 153;   // contacts_10.vtu: 1.07 MB
  r.vtu_bytes_per_point = 3.6;     // fields_10.vtu: 388 kB for 1,331 points x 82 values
  // Peak RSS of the small preset's run (223 MB) less what it held.
  r.process_bytes = 200e6;
  r.sim_bytes_per_particle = 1500;
  return r;
}

CostEstimate estimate_cost(const Scene& s, const CostRates& rates) {
  CostEstimate e;
  e.rates = rates;
  Model m(s, rates);
  m.n0 = particle_count(s);
  m.v_mean = kPi / 6 * mean_cube_diameter(s);
  m.n_density = kPackingFraction / m.v_mean;
  if (s.hopper) {
    m.R = s.hopper->diameter / 2;
    if (const std::optional<SizeMoments> sizes = scene_size_moments(s)) {
      const double w =
          beverloo_rate(kPackingFraction * s.material.density, s.hopper->orifice_diameter, *sizes,
                        DischargeSummary::kC, DischargeSummary::kK, std::abs(s.gravity[2]));
      m.beverloo = std::isfinite(w) && w > 0 ? w : 0;
    }
    // The stagnant ring a flat bottom keeps: a cone at the angle of repose from the orifice's
    // rim up the wall.
    const double r0 = std::min(m.R, s.hopper->orifice_diameter / 2);
    const double volume = 2 * kPi * kReposeTangent *
                          (std::pow(m.R, 3) / 3 - r0 * m.R * m.R / 2 + std::pow(r0, 3) / 6);
    m.stagnant = kPackingFraction * volume / m.v_mean;
  }
  const AveragingSettings& av = s.averaging;
  m.light = !av.fields.needs_contacts();
  m.ring = !av.symmetric_two_point && av.azimuthal_samples == 0;
  m.azimuths = av.symmetric_two_point ? 2 : av.azimuthal_samples;
  const double nr = axis_points(av.grid.r_max, av.grid.spacing);
  const double nz = axis_points(av.grid.z_max - av.grid.z_min, av.grid.spacing);
  m.grid_points = nr * nz;
  m.grid_points_probes = ((nr - 1) * m.azimuths + 1) * nz;
  if (av.wants_frames()) {
    m.support = SpatialKernel(av.kernel, av.spatial_width).support();
    // analysis/fields.cpp: lattice spacing h / ceil(64 h / support).
    const double per_cell = std::max(1.0, std::ceil(av.grid.spacing * 64 / m.support));
    m.ring_nodes = std::pow(m.support * per_cell / av.grid.spacing, 2) / 4096;
    const SamplePlan plan(std::vector<double>{0.0}, av);
    m.samples_per_frame = av.temporal_width > 0 ? 2.0 * plan.half_count() + 1 : 1;
  }
  e.particles = m.n0;
  e.grid_points = av.wants_frames() ? m.grid_points : 0;
  e.azimuths = m.azimuths;
  e.samples_per_frame = m.samples_per_frame;
  e.contacts_per_particle = m.contacts_per_particle;
  e.particles_in_reach = av.wants_frames() ? m.reach(m.n0) : 0;
  e.expected = run_case(m, false);
  e.bound = run_case(m, true);

  // The longest piece of work that does not look at the stop flag.
  std::vector<std::pair<std::string, double>> pieces;
  pieces.push_back({"one simulation step", m.n0 / rates.particle_steps_per_s});
  if (s.particles.kind == SourceKind::Fill) {
    pieces.push_back({"the fill", m.n0 / rates.fill_particles_per_s});
  }
  const double pixels = static_cast<double>(s.render.width) * s.render.height;
  if (!s.render.times.empty()) {
    const double section = m.R > 0 ? std::min(1.0, 2.0 / (kPi * m.R)) : 0.1;
    pieces.push_back(
        {"one image " + std::to_string(s.render.width) + " x " + std::to_string(s.render.height),
         rates.image_seconds + pixels * rates.image_seconds_per_pixel +
             m.n0 * section * rates.image_seconds_per_particle});
    pieces.push_back(
        {"one contacts VTU", m.n0 * m.contacts_per_particle * rates.vtu_seconds_per_contact});
  }
  const double snapshot_bytes =
      m.n0 * (kParticleRecord + ((s.output.contacts || !s.render.times.empty())
                                     ? m.contacts_per_particle * kContactRecord
                                     : 0));
  pieces.push_back({"one snapshot write", snapshot_bytes / rates.write_bytes_per_s});
  pieces.push_back(
      {"the checkpoint written at a stop", e.bound.checkpoint_bytes / rates.write_bytes_per_s});
  if (av.wants_frames()) {
    pieces.push_back({"one fields frame write",
                      m.grid_points * doubles_per_point(av.fields) * 8 / rates.write_bytes_per_s});
    const double probe = m.samples_per_frame *
                         std::min(m.n0, m.n_density * 4.0 / 3.0 * kPi * std::pow(m.support, 3));
    pieces.push_back({"one averaging probe", probe / rates.averaging_visits_per_s * rates.threads *
                                                 (m.light ? rates.averaging_light : 1.0)});
  }
  for (const auto& [what, sec] : pieces) {
    if (sec > e.stop_latency_s) {
      e.stop_latency_s = sec;
      e.stop_latency_what = what;
    }
  }

  // What drives the bound.
  const CostCase& b = e.bound;
  const std::vector<std::pair<std::string, double>> parts = {
      {"simulation", b.simulation_s + b.fill_s},
      {"averaging", b.averaging_s},
      {"rendering", b.rendering_s},
      {"writing", b.writing_s}};
  e.work_part = pick(parts);
  if (e.work_part == "simulation") {
    e.work_key = pick({{key_of_particles(s), m.n0 / 2500},
                       {"time_step", 0.001 / s.time_step},
                       {stage_key(s), b.simulated_time / 462}});
  } else if (e.work_part == "averaging") {
    e.work_key = averaging_key(s, e);
  } else if (e.work_part == "rendering") {
    e.work_key = render_key(s);
  } else {
    e.work_key = s.output.snapshot_interval > 0 ? "output.snapshot_interval" : key_of_particles(s);
  }
  const std::vector<std::pair<std::string, double>> kinds = {
      {"snapshots", b.snapshot_bytes},   {"contacts", b.contact_bytes}, {"fields", b.fields_bytes},
      {"images", b.image_bytes},         {"vtus", b.vtu_bytes},         {"series", b.series_bytes},
      {"checkpoint", b.checkpoint_bytes}};
  e.output_part = pick(kinds);
  if (e.output_part == "snapshots") {
    e.output_key = "output.snapshot_interval";
  } else if (e.output_part == "contacts") {
    // The contacts ride on the snapshots: their count is what multiplies them.
    e.output_key = s.output.contacts && s.output.snapshot_interval > 0 ? "output.snapshot_interval"
                                                                       : "render.times";
  } else if (e.output_part == "fields") {
    e.output_key = pick({{"averaging.every", av.every > 0 ? b.frames : 0},
                         {"averaging.times", static_cast<double>(av.times.size())},
                         {"averaging.grid.spacing", m.grid_points / 1331}});
  } else if (e.output_part == "images") {
    e.output_key = render_key(s);
  } else if (e.output_part == "vtus") {
    e.output_key = "render.times";
  } else if (e.output_part == "series") {
    e.output_key = "output.series_interval";
  } else {
    e.output_key = key_of_particles(s);
  }
  return e;
}

namespace {

nlohmann::json case_json(const CostCase& c) {
  return {{"simulated_time", c.simulated_time},
          {"steps", c.steps},
          {"particle_steps", c.particle_steps},
          {"discharge_time", c.discharge_time},
          {"particles_end", c.particles_end},
          {"frames", c.frames},
          {"averaging_probes", c.averaging_probes},
          {"averaging_visits", c.averaging_visits},
          {"snapshots", c.snapshots},
          {"images", c.images},
          {"vtus", c.vtus},
          {"seconds",
           {{"simulation", c.simulation_s},
            {"fill", c.fill_s},
            {"averaging", c.averaging_s},
            {"rendering", c.rendering_s},
            {"writing", c.writing_s},
            {"total", c.total_s}}},
          {"output_bytes",
           {{"snapshots", c.snapshot_bytes},
            {"contacts", c.contact_bytes},
            {"fields", c.fields_bytes},
            {"images", c.image_bytes},
            {"vtus", c.vtu_bytes},
            {"series", c.series_bytes},
            {"checkpoint", c.checkpoint_bytes},
            {"total", c.output_bytes}}},
          {"peak_memory_bytes", c.peak_memory_bytes}};
}

std::string seconds_text(double s) {
  char buf[64];
  if (!std::isfinite(s)) return "inf";
  if (s < 1) {
    std::snprintf(buf, sizeof buf, "%.2f s", s);
  } else if (s < 120) {
    std::snprintf(buf, sizeof buf, "%.0f s", s);
  } else if (s < 7200) {
    std::snprintf(buf, sizeof buf, "%.1f min", s / 60);
  } else if (s < 2 * 86400) {
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
  } else {
    std::snprintf(buf, sizeof buf, "%.3g days", s / 86400);
  }
  return buf;
}

}  // namespace

nlohmann::json to_json(const CostEstimate& e) {
  return {{"particles", e.particles},
          {"grid_points", e.grid_points},
          {"azimuths", e.azimuths},
          {"samples_per_frame", e.samples_per_frame},
          {"particles_in_reach", e.particles_in_reach},
          {"contacts_per_particle", e.contacts_per_particle},
          {"expected", case_json(e.expected)},
          {"bound", case_json(e.bound)},
          {"wall_seconds", e.expected.total_s},
          {"wall_seconds_bound", e.bound.total_s},
          {"output_bytes", e.expected.output_bytes},
          {"output_bytes_bound", e.bound.output_bytes},
          {"peak_memory_bytes", e.bound.peak_memory_bytes},
          {"stop_latency_seconds", e.stop_latency_s},
          {"stop_latency_what", e.stop_latency_what},
          {"work_part", e.work_part},
          {"work_key", e.work_key},
          {"output_part", e.output_part},
          {"output_key", e.output_key},
          {"threads", e.rates.threads},
          {"rates",
           {{"particle_steps_per_s", e.rates.particle_steps_per_s},
            {"averaging_visits_per_s", e.rates.averaging_visits_per_s},
            {"averaging_probes_per_s", e.rates.averaging_probes_per_s},
            {"write_bytes_per_s", e.rates.write_bytes_per_s}}}};
}

std::string describe(const CostEstimate& e) {
  std::ostringstream o;
  const auto line = [&](const char* what, const CostCase& c) {
    o << "  " << what << ": " << seconds_text(c.total_s) << " on " << e.rates.threads
      << " threads (simulation " << seconds_text(c.simulation_s + c.fill_s) << ", averaging "
      << seconds_text(c.averaging_s) << ", rendering " << seconds_text(c.rendering_s)
      << ", writing " << seconds_text(c.writing_s) << "); output " << format_bytes(c.output_bytes)
      << "; peak memory " << format_bytes(c.peak_memory_bytes) << "\n";
  };
  char buf[256];
  o << "cost estimate (run/estimate.hpp; rates of hopper bench on this machine):\n";
  std::snprintf(buf, sizeof buf,
                "  %.0f particles, %.4g particle-steps expected (%.4g at most), %.4g frames x %.0f "
                "samples x %.4g grid points x %.0f azimuths x %.3g particles in reach\n",
                e.particles, e.expected.particle_steps, e.bound.particle_steps, e.expected.frames,
                e.samples_per_frame, e.grid_points, e.azimuths, e.particles_in_reach);
  o << buf;
  line("expected", e.expected);
  line("at most (every stage to its max_duration, nobody leaving)", e.bound);
  const CostCase& b = e.bound;
  o << "  output at most: snapshots " << format_bytes(b.snapshot_bytes) << ", contacts "
    << format_bytes(b.contact_bytes) << ", fields " << format_bytes(b.fields_bytes) << ", images "
    << format_bytes(b.image_bytes) << ", VTUs " << format_bytes(b.vtu_bytes) << ", series "
    << format_bytes(b.series_bytes) << ", checkpoint " << format_bytes(b.checkpoint_bytes) << "\n";
  o << "  most of the work: " << e.work_part << " (" << e.work_key
    << "); most of the output: " << e.output_part << " (" << e.output_key << ")\n";
  o << "  a stop takes effect within " << seconds_text(e.stop_latency_s) << " ("
    << e.stop_latency_what << ")\n";
  return o.str();
}

}  // namespace hopper
