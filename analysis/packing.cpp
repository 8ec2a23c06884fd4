#include "analysis/packing.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

#include "sim/sources.hpp"
#include "sim/vec.hpp"

namespace hopper {

PackingReport measure_packing(const Snapshot& s, double hopper_radius, double z0, double density,
                              double margin, int samples) {
  PackingReport r;
  double r_max = 0;
  for (std::size_t k = 0; k < s.id.size(); ++k) {
    if (s.position[k].z() < z0) continue;
    ++r.particles;
    r.top = std::max(r.top, s.position[k].z() + s.radius[k]);
    r.particle_volume += 4.0 / 3.0 * M_PI * std::pow(s.radius[k], 3);
    r_max = std::max(r_max, s.radius[k]);
  }
  const double rho_max = hopper_radius - margin;
  const double z_lo = z0 + margin, z_hi = r.top - 2.0 * margin;
  if (r.particles == 0 || rho_max <= 0 || z_hi <= z_lo) return r;

  // Points in the interior region, tested against the spheres through a hash grid.
  const double cell = 2.0 * r_max;
  auto key = [&](const Vec3& x) {
    const auto ix = static_cast<std::int64_t>(std::floor(x.x() / cell));
    const auto iy = static_cast<std::int64_t>(std::floor(x.y() / cell));
    const auto iz = static_cast<std::int64_t>(std::floor(x.z() / cell));
    return (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791);
  };
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> grid;
  for (std::size_t k = 0; k < s.id.size(); ++k) grid[key(s.position[k])].push_back(static_cast<std::uint32_t>(k));
  Random rng(12345);
  int inside = 0;
  for (int q = 0; q < samples; ++q) {
    const double rho = rho_max * std::sqrt(rng.uniform()), phi = 2.0 * M_PI * rng.uniform();
    const Vec3 p(rho * std::cos(phi), rho * std::sin(phi), rng.uniform(z_lo, z_hi));
    bool hit = false;
    for (int dx = -1; dx <= 1 && !hit; ++dx)
      for (int dy = -1; dy <= 1 && !hit; ++dy)
        for (int dz = -1; dz <= 1 && !hit; ++dz) {
          auto it = grid.find(key(p + Vec3(dx * cell, dy * cell, dz * cell)));
          if (it == grid.end()) continue;
          for (std::uint32_t k : it->second) {
            if ((s.position[k] - p).squaredNorm() < s.radius[k] * s.radius[k]) {
              hit = true;
              break;
            }
          }
        }
    inside += hit ? 1 : 0;
  }
  r.packing_fraction = static_cast<double>(inside) / samples;
  r.bulk_density = r.packing_fraction * density;
  r.bed_height = r.particle_volume / (r.packing_fraction * M_PI * hopper_radius * hopper_radius);
  return r;
}

}  // namespace hopper
