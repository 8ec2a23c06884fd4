// What a scene will cost before anything runs (`hopper validate`, POST /api/estimate, and the
// service's admission: hopper serve --max-work, --max-output-bytes): the work of each part of a
// run counted from the typed scene alone (no fill is made, nothing is allocated), turned into
// seconds by per-unit costs measured on this machine with `hopper bench`
// (bench/results/estimate-*.md), and the bytes each output writes from the record sizes of
// io/snapshot_h5, io/fields_h5 and measured PNG and VTU sizes.
//
// Two figures for everything:
// - `expected`: the stages as they are likely to go. A stage with `until` lasts its modelled
//   length clamped to [min_duration, max_duration]: a settling bed comes to rest about
//   kSettleTime after the fill has fallen; a discharge through a flat bottom runs to its
//   max_duration (the ring of particles the bottom keeps rattles above the threshold, as in the
//   small preset's run), one without such a ring ends kEmptyTail after the flow stops. The
//   particles leave at Beverloo's rate (C = 0.58, k = 1.5, the bulk density of a packing at
//   kPackingFraction, times the measured kBeverlooFactor) down to that ring, so later frames,
//   snapshots and steps cost less.
// - `bound`: every `until` stage runs to its max_duration and no particle ever leaves: what a
//   scene can cost at most. The service's limits apply to the bound (a client chooses the
//   scene; the condition that would end it early is not its promise).
//
// The work: particle-steps (the particles simulated at each step, summed); averaging
// (frames x samples per frame x grid points x azimuths x particles within the spatial kernel's
// reach of a probe: the ball of the kernel's support cut by the bed, at the bed's number density;
// for the continuous average, azimuthal_samples 0, frames x samples x particles spread plus
// frames x grid points within the bed's reach gathered);
// rendering (images by pixels and particles in the central section, VTU files by particles and
// contacts); output bytes per kind (snapshots, contacts, fields, images, VTUs, series, checkpoint);
// peak memory. And stop_latency_s: the longest piece of work that does not look at the stop flag
// (one step, one image, one VTU, one HDF5 write, one probe): how late a stop can take effect.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scene/scene.hpp"

namespace hopper {

// Per-unit costs on this machine at `threads` OpenMP threads (the service's default: both
// cores). Defaults measured with `hopper bench` (bench/results/estimate-*.md).
struct CostRates {
  int threads = 2;
  double particle_steps_per_s = 0;    // the simulation [1/s]
  double step_seconds = 0;            // a step's cost whatever its particles [s]
  double averaging_visits_per_s = 0;  // particle visits of a probe, contact fields asked [1/s]
  double averaging_probes_per_s = 0;  // probes x samples, their fixed cost [1/s]
  double averaging_light = 0;         // the cost without contact fields, as a fraction
  // The continuous azimuthal average (azimuthal_samples 0, ring kernels): particles of a sample
  // spread (with their contacts when contact fields are asked), and grid points gathered (per
  // 4096 lattice nodes of the kernel's reach, (support / lattice spacing)^2) [1/s].
  double ring_particles_per_s = 0;
  double ring_points_per_s = 0;
  double ring_light = 0;                  // the cost without contact fields, as a fraction
  double image_seconds = 0;               // an image's fixed cost [s]
  double image_seconds_per_pixel = 0;     // [s]
  double image_seconds_per_particle = 0;  // per particle of the central section drawn [s]
  double vtu_seconds_per_particle = 0;    // particles_T.vtu [s]
  double vtu_seconds_per_contact = 0;     // contacts_T.vtu [s]
  double vtu_seconds_per_point = 0;       // fields_T.vtu, per grid point [s]
  double write_bytes_per_s = 0;           // HDF5 appends [bytes/s]
  double fill_particles_per_s = 0;        // the random fill before the first step [1/s]
  double png_bytes = 0;                   // a PNG's size: this plus per pixel (measured) [bytes]
  double png_bytes_per_pixel = 0;         // [bytes]
  double vtu_bytes_per_point = 0;         // fields_T.vtu, per grid point and field value [bytes]
  double vtu_bytes_per_particle = 0;      // particles_T.vtu [bytes]
  double vtu_bytes_per_contact = 0;       // contacts_T.vtu [bytes]
  double process_bytes = 0;               // the process before any run (VTK, OSMesa, ...) [bytes]
  double sim_bytes_per_particle = 0;      // particles, neighbour list, histories, walls [bytes]
};
// The rates measured on this machine (run/estimate.cpp cites the bench record).
CostRates default_rates();

// Figures of one reading of the stages (expected or bound).
struct CostCase {
  double simulated_time = 0;  // [sqrt(d/g)]
  double steps = 0;
  double particle_steps = 0;
  double discharge_time = 0;  // the discharge clock at the end [sqrt(d/g)]
  double particles_end = 0;   // left at the end

  double frames = 0;  // fields frames
  // Probes: frames x samples x probes, summed; visits: frames x samples x probes x particles
  // in reach. For the continuous average: probes are frames x grid points within the bed's
  // reach (x lattice nodes / 4096), visits frames x samples x particles.
  double averaging_probes = 0;
  double averaging_visits = 0;
  double snapshots = 0;  // stored in snapshots.h5 (regular and at render times)
  double images = 0, vtus = 0;

  // Seconds of compute at the rates' thread count.
  double simulation_s = 0, fill_s = 0, averaging_s = 0, rendering_s = 0, writing_s = 0;
  double total_s = 0;  // their sum: the parts share the cores, so they add up

  // Bytes written, by kind.
  double snapshot_bytes = 0;  // particle records
  double contact_bytes = 0;   // contact records stored with the snapshots
  double fields_bytes = 0, image_bytes = 0, vtu_bytes = 0, series_bytes = 0, checkpoint_bytes = 0;
  double output_bytes = 0;  // all of them

  double peak_memory_bytes = 0;
};

struct CostEstimate {
  double particles = 0;  // at the start
  double grid_points = 0;
  double azimuths = 0;
  double samples_per_frame = 0;
  double particles_in_reach = 0;  // of a probe, mean over the grid, the full bed
  double contacts_per_particle = 0;
  CostCase expected, bound;
  double stop_latency_s = 0;      // the longest piece of work that does not see a stop [s]
  std::string stop_latency_what;  // which ("one image 1024 x 768", ...)
  // The key path that most drives the bound's compute and the bound's bytes (for a refusal:
  // "averaging.azimuthal_samples"), and each part's share of the bound's seconds.
  std::string work_key, output_key;
  std::string work_part, output_part;  // "averaging", "snapshots", ...
  CostRates rates;
};

// The estimate of a parsed scene. Never allocates by the scene's sizes: a hostile grid or
// azimuth count costs the estimate nothing.
CostEstimate estimate_cost(const Scene& scene, const CostRates& rates = default_rates());

nlohmann::json to_json(const CostEstimate& e);
// A few lines for a person (hopper validate).
std::string describe(const CostEstimate& e);

}  // namespace hopper
