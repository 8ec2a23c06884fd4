// sim/sources.*, the random fill of a hopper: the count asked, diameters in range and uniform,
// every sphere inside the walls and above the bottom, no two overlapping, speeds within
// initial_speed, the fill region's height, the same packing for the same seed; and a fill that
// cannot be placed is a SourceError.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "sim/sources.hpp"

namespace hopper {
namespace {

TEST(Fill, PlacesEveryParticleInsideWithoutOverlaps) {
  FillDef fill;
  fill.count = 2000;
  fill.diameter_min = 0.8;
  fill.diameter_max = 1.0;
  fill.initial_speed = 0.5;
  HopperDef hopper;
  hopper.diameter = 10;
  hopper.orifice_diameter = 4;
  hopper.height = 100;
  const std::vector<ParticleInit> p = fill_hopper(fill, hopper, 7);
  ASSERT_EQ(p.size(), 2000u);
  const double top = fill_height(fill, hopper.diameter);
  double mean_d = 0;
  for (const ParticleInit& q : p) {
    const double r = q.diameter / 2;
    EXPECT_GE(q.diameter, fill.diameter_min);
    EXPECT_LE(q.diameter, fill.diameter_max);
    const double rho = std::hypot(q.position[0], q.position[1]);
    EXPECT_LE(rho + r, hopper.diameter / 2 + 1e-12) << "inside the cylinder";
    EXPECT_GE(q.position[2] - r, -1e-12) << "above the bottom";
    EXPECT_LE(q.position[2] + r, top + 1e-9) << "within the fill region";
    const double speed = std::hypot(q.velocity[0], q.velocity[1], q.velocity[2]);
    EXPECT_LE(speed, fill.initial_speed + 1e-12);
    mean_d += q.diameter;
  }
  mean_d /= static_cast<double>(p.size());
  // Uniform in [0.8, 1]: mean 0.9, standard error 0.2 / sqrt(12 * 2000) = 0.0013.
  EXPECT_NEAR(mean_d, 0.9, 0.005);
  double worst = 0;
  for (std::size_t a = 0; a < p.size(); ++a) {
    for (std::size_t b = a + 1; b < p.size(); ++b) {
      const double dx = p[a].position[0] - p[b].position[0], dy = p[a].position[1] - p[b].position[1],
                   dz = p[a].position[2] - p[b].position[2];
      const double overlap = (p[a].diameter + p[b].diameter) / 2 - std::sqrt(dx * dx + dy * dy + dz * dz);
      worst = std::max(worst, overlap);
    }
  }
  EXPECT_LE(worst, 0.0) << "no two spheres overlap";

  // The same seed, the same packing to the bit; another seed, another.
  const std::vector<ParticleInit> again = fill_hopper(fill, hopper, 7);
  const std::vector<ParticleInit> other = fill_hopper(fill, hopper, 8);
  EXPECT_TRUE(std::equal(p.begin(), p.end(), again.begin()));
  EXPECT_FALSE(p.front() == other.front());
}

TEST(Fill, TooManyForTheHopperIsASourceError) {
  FillDef fill;
  fill.count = 5000;
  HopperDef hopper;
  hopper.diameter = 5;
  hopper.height = 3;  // the region is capped at the hopper's height
  EXPECT_THROW(fill_hopper(fill, hopper, 1), SourceError);
}

}  // namespace
}  // namespace hopper
