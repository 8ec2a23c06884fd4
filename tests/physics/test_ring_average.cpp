// The continuous azimuthal average (the ring kernels, azimuthal_samples 0) on a bed of the
// paper's size against the converged reference: the direct computation on 256 azimuths with
// line integrals to 1e-7, on the paper's grid and kernel (S_B, L_p = 4, r 0..10 x z 0..60 at
// 0.5), one sample, moving as a discharging hopper. The fields linear in the particles' and
// contacts' sums (density, spin supply, stress and couple stress and their contact and wall
// parts) no farther than 16 azimuths (the default before) and within 1e-3 of their scale. The
// fields that follow from the motion are recorded, not held: the ring's velocity is its
// momentum over its density, the probes' the mean of P / rho over the probes, and where a
// probe sees few particles (the sparse top of the bed by the wall) the two differ at first
// order (measured 0.14 of the velocity's scale and 0.22 of the angular velocity's there, 16
// azimuths 0.03 and 0.06; 4.5e-4 where the density is above 0.6 of its largest, 16 azimuths
// 1.9e-4 against 64). About 2 minutes on 2 threads (the reference is 16 times 16 azimuths).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "analysis/fields.hpp"
#include "tests/support/fields_packings.hpp"

namespace hopper::test {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST(RingAverage, PaperSizedBedAgainstTheConvergedReference) {
  Snapshot bed = synthetic_bed(24000, 10.0, 3);
  Random rng(4);  // moving as a discharging hopper: a mean flow, 2 % fluctuations
  for (std::size_t k = 0; k < bed.position.size(); ++k) {
    const Vec3& x = bed.position[k];
    bed.velocity[k] =
        Vec3(-0.02 * x.x(), -0.02 * x.y(), -0.5 + 0.005 * x.z()) + random_vector(rng, 0.02);
    bed.angular_velocity[k] = Vec3(0, 0, 0.1) + random_vector(rng, 0.05);
  }
  AveragingSettings st;
  st.kernel = KernelKind::SB;
  st.spatial_width = 4;
  st.temporal_width = 0;
  st.grid = FieldGrid{10, 0, 60, 0.5};
  auto frame = [&](int azimuths, double& took) {
    st.azimuthal_samples = azimuths;
    const auto t0 = std::chrono::steady_clock::now();
    FieldFrame f = compute_frame(one_sample(bed), st, kUnitDensity, 0, 0);
    took = seconds_since(t0);
    return f;
  };
  double t_ref = 0, t_old = 0, t_ring = 0;
  const FieldFrame ring = frame(0, t_ring);
  const FieldFrame old = frame(16, t_old);
  const FieldFrame ref = frame(256, t_ref);
  std::printf("[ measured ] one sample: ring %.2f s, 16 azimuths %.1f s, 256 azimuths %.1f s\n",
              t_ring, t_old, t_ref);
  expect_closer_than(ring, old, ref, false);
}

}  // namespace
}  // namespace hopper::test
