// The steady discharge rate of a hopper run, and Beverloo's prediction of it (PHYSICS.md,
// "The hopper"; bench/beverloo.py does the same from a run directory).
//
// Rate: the least-squares slope of the discharged count against time over the rows where
// between `from` and `to` (10 % and 60 % by default) of the initial particles have left: past
// the start-up of the flow and before the bed is so low that the rate falls. Beverloo:
// W = C rho_b sqrt(g) (D0 - k d)^(5/2) [mass per time], with C about 0.58, k about 1.5, rho_b
// the bulk density of the settled bed and d the mean diameter; divided by the mean particle
// mass it is particles per time, as the fitted rate.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "scene/scene.hpp"

namespace hopper {

// One row of a run's series (series.csv's `time` and `discharged`).
struct DischargePoint {
  double time = 0;        // [sqrt(d/g)]
  double discharged = 0;  // particles counted as discharged so far
};

struct DischargeFit {
  // The series reached the window's upper end (`to` x initial) and had two rows of different
  // times inside it; otherwise rate is NaN.
  bool reached = false;
  double rate = 0;                // particles per time unit [1 / sqrt(d/g)]
  double t_begin = 0, t_end = 0;  // the first and last row of the window [sqrt(d/g)]
  std::size_t points = 0;         // rows in the window
  // The centroid of the window's rows, which the fitted line passes through: discharged(t) =
  // mean_discharged + rate (t - mean_time).
  double mean_time = 0, mean_discharged = 0;
};

// rows in any order of time; `initial`: the particles there were before the discharge.
DischargeFit fit_discharge_rate(const std::vector<DischargePoint>& rows, double initial,
                                double from = 0.1, double to = 0.6);

// Mean diameter and mean mass of spheres whose diameters are uniform in [d_min, d_max], of
// density rho_p: <d> = (d_min + d_max) / 2, <m> = rho_p pi / 6 <d^3>.
struct SizeMoments {
  double mean_diameter = 0;  // [d]
  double mean_mass = 0;      // [m]
};
SizeMoments uniform_size_moments(double d_min, double d_max, double density);
// The scene's initial particles: a fill's uniform distribution, or a list's own diameters; none
// for a particle file (its sizes are not in the scene).
std::optional<SizeMoments> scene_size_moments(const Scene& scene);

// Beverloo's rate in particles per time unit [1 / sqrt(d/g)]: bulk_density [m / d^3],
// orifice diameter D0 [d], g [g]. NaN when D0 <= k <d> (no flow predicted).
double beverloo_rate(double bulk_density, double orifice_diameter, const SizeMoments& sizes,
                     double C = 0.58, double k = 1.5, double g = 1.0);

// What a hopper run's series says of its discharge (hopper sweep's columns, the dashboard's
// plot): the fit over 10-60 % of `initial`, and Beverloo's rate for the scene's hopper and
// sizes with the measured bulk density (NaN when unknown: no hopper, no packing yet, no sizes).
struct DischargeSummary {
  DischargeFit fit;
  double beverloo = 0;  // particles per time unit, or NaN [1 / sqrt(d/g)]
  double bulk_density = 0;           // as given [m / d^3]
  std::optional<SizeMoments> sizes;  // scene_size_moments
  static constexpr double kC = 0.58, kK = 1.5, kFrom = 0.1, kTo = 0.6;
};
DischargeSummary summarize_discharge(const Scene& scene, const std::vector<DischargePoint>& rows,
                                     double initial, double bulk_density);

}  // namespace hopper
