// Particle sources (SPEC.md `particles`): the random fill of the hopper, or a given list.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <vector>

#include "scene/failure.hpp"
#include "scene/scene.hpp"

namespace hopper {

// A source that cannot be realised (a fill that does not fit): a scene error, exit 2.
struct SourceError : Failure {
  explicit SourceError(const std::string& what) : Failure(FailureKind::InvalidInput, what) {}
};

// Deterministic uniform numbers from the scene's seed; the same on every platform (unlike the
// standard library's distributions).
class Random {
 public:
  explicit Random(std::uint64_t seed);
  double uniform();  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t s_[4];
};

// Random sequential insertion into the hopper, no overlaps (with each other or the walls),
// velocities of uniformly random direction and magnitude uniform in [0, initial_speed]. The
// region is the cylinder up to the height that gives `volume_fraction` (capped at the hopper's
// height). Throws SourceError when a particle cannot be placed.
std::vector<ParticleInit> fill_hopper(const FillDef& fill, const HopperDef& hopper,
                                      std::uint64_t seed);

// Height of the fill region that holds `fill` at its volume fraction in a hopper of diameter D.
double fill_height(const FillDef& fill, double hopper_diameter);

// The particles a scene starts with.
std::vector<ParticleInit> initial_particles(const Scene& scene);

}  // namespace hopper
