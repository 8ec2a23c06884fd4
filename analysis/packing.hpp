// How a packing in a cylindrical hopper sits: its top, its volume fraction in the interior, and
// the bed height that volume fraction implies (the paper's "packing with height of about 47 d").
#pragma once

#include <cstdint>

#include "sim/snapshot.hpp"

namespace hopper {

struct PackingReport {
  std::int64_t particles = 0;  // centres inside the hopper (above the bottom)
  double top = 0;              // highest particle surface [d]
  // Solid volume fraction in the interior: rho < R - margin, margin < z < top - 2 margin,
  // estimated from `samples` random points (standard error about 0.001 for 200,000).
  double packing_fraction = 0;
  double bulk_density = 0;   // packing_fraction x rho_p [m / d^3]
  double bed_height = 0;     // particle volume / (packing_fraction x pi R^2) [d]
  double particle_volume = 0;  // [d^3]
};

// R: the hopper's radius; z0: the bottom's height; density: rho_p.
PackingReport measure_packing(const Snapshot& s, double hopper_radius, double z0, double density,
                              double margin = 1.5, int samples = 200000);

}  // namespace hopper
