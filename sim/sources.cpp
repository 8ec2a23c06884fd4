#include "sim/sources.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace hopper {

namespace {
std::uint64_t splitmix(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
}  // namespace

Random::Random(std::uint64_t seed) {
  for (auto& s : s_) s = splitmix(seed);
}

double Random::uniform() {  // xoshiro256+
  const std::uint64_t result = s_[0] + s_[3];
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return static_cast<double>(result >> 11) * 0x1.0p-53;
}

double fill_height(const FillDef& fill, double hopper_diameter) {
  const double a = fill.diameter_min, b = fill.diameter_max;
  const double mean_d3 = b > a ? (b * b * b * b - a * a * a * a) / (4.0 * (b - a)) : a * a * a;
  const double volume = static_cast<double>(fill.count) * M_PI / 6.0 * mean_d3;
  const double reach = hopper_diameter / 2.0 - b / 2.0;
  return volume / fill.volume_fraction / (M_PI * reach * reach) + b;
}

std::vector<ParticleInit> fill_hopper(const FillDef& fill, const HopperDef& hopper,
                                      std::uint64_t seed) {
  Random rng(seed);
  const std::size_t n = static_cast<std::size_t>(fill.count);
  std::vector<double> diam(n);
  for (double& d : diam) d = rng.uniform(fill.diameter_min, fill.diameter_max);
  // Largest first: the small ones find the gaps.
  std::sort(diam.begin(), diam.end(), std::greater<>());

  const double margin = 1e-3;  // clearance from the walls [d]
  const double radius = hopper.diameter / 2.0;
  const double top = std::min(hopper.height, fill_height(fill, hopper.diameter));
  const double cell = fill.diameter_max;
  const auto nxy = static_cast<std::int64_t>(std::ceil(2.0 * radius / cell)) + 1;
  const auto nz = static_cast<std::int64_t>(std::ceil(top / cell)) + 1;
  std::vector<std::vector<std::uint32_t>> grid(static_cast<std::size_t>(nxy * nxy * nz));
  auto cell_of = [&](double v, double lo, std::int64_t nmax) {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((v - lo) / cell)), 0,
                                    nmax - 1);
  };

  std::vector<ParticleInit> out;
  out.reserve(n);
  const int max_tries = 20000;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = diam[k] / 2.0;
    const double reach = radius - r - margin;
    const double z_lo = r + margin, z_hi = top - r;
    if (reach <= 0 || z_hi <= z_lo) {
      throw SourceError("particles.fill: a particle of diameter " + std::to_string(diam[k]) +
                        " does not fit in the hopper");
    }
    bool placed = false;
    for (int attempt = 0; attempt < max_tries && !placed; ++attempt) {
      const double rho = reach * std::sqrt(rng.uniform());
      const double phi = 2.0 * M_PI * rng.uniform();
      const Vec3Array c{rho * std::cos(phi), rho * std::sin(phi), rng.uniform(z_lo, z_hi)};
      const std::int64_t cx = cell_of(c[0], -radius, nxy), cy = cell_of(c[1], -radius, nxy),
                         cz = cell_of(c[2], 0.0, nz);
      bool free = true;
      for (std::int64_t z = std::max<std::int64_t>(0, cz - 1); free && z <= std::min(nz - 1, cz + 1); ++z)
        for (std::int64_t y = std::max<std::int64_t>(0, cy - 1); free && y <= std::min(nxy - 1, cy + 1); ++y)
          for (std::int64_t x = std::max<std::int64_t>(0, cx - 1); free && x <= std::min(nxy - 1, cx + 1); ++x)
            for (std::uint32_t q : grid[static_cast<std::size_t>((z * nxy + y) * nxy + x)]) {
              const auto& o = out[q].position;
              const double dx = o[0] - c[0], dy = o[1] - c[1], dz = o[2] - c[2];
              const double s = r + out[q].diameter / 2.0;
              if (dx * dx + dy * dy + dz * dz < s * s) {
                free = false;
                break;
              }
            }
      if (!free) continue;
      ParticleInit pi;
      pi.position = c;
      pi.diameter = diam[k];
      // Uniform direction, magnitude uniform in [0, initial_speed].
      const double cz_dir = rng.uniform(-1.0, 1.0), az = 2.0 * M_PI * rng.uniform();
      const double sz = std::sqrt(std::max(0.0, 1.0 - cz_dir * cz_dir));
      const double speed = fill.initial_speed * rng.uniform();
      pi.velocity = {speed * sz * std::cos(az), speed * sz * std::sin(az), speed * cz_dir};
      grid[static_cast<std::size_t>((cz * nxy + cy) * nxy + cx)].push_back(
          static_cast<std::uint32_t>(out.size()));
      out.push_back(pi);
      placed = true;
    }
    if (!placed) {
      throw SourceError("particles.fill: could not place particle " + std::to_string(k + 1) +
                        " of " + std::to_string(n) + " without overlap in a region " +
                        std::to_string(top) +
                        " d high; lower particles.fill.volume_fraction or raise hopper.height "
                        "(the fill needs " +
                        std::to_string(fill_height(fill, hopper.diameter)) + " d)");
    }
  }
  return out;
}

std::vector<ParticleInit> initial_particles(const Scene& scene) {
  if (scene.particles.kind == SourceKind::Fill) {
    if (!scene.hopper) throw SourceError("particles.fill: needs a hopper");
    return fill_hopper(scene.particles.fill, *scene.hopper, scene.seed);
  }
  return scene.particles.list;
}

}  // namespace hopper
