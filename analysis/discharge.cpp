#include "analysis/discharge.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hopper {

DischargeFit fit_discharge_rate(const std::vector<DischargePoint>& rows, double initial,
                                double from, double to) {
  DischargeFit fit;
  fit.rate = std::numeric_limits<double>::quiet_NaN();
  const double lo = from * initial, hi = to * initial;
  bool passed = false;
  double st = 0, sd = 0;
  std::size_t n = 0;
  double t_min = INFINITY, t_max = -INFINITY;
  for (const DischargePoint& p : rows) {
    passed |= p.discharged >= hi;
    if (p.discharged < lo || p.discharged > hi) continue;
    st += p.time;
    sd += p.discharged;
    ++n;
    t_min = std::min(t_min, p.time);
    t_max = std::max(t_max, p.time);
  }
  fit.points = n;
  if (!passed || n < 2 || !(t_max > t_min)) return fit;
  // Centred sums: the slope is cov(t, n) / var(t), without the cancellation of raw sums.
  const double mt = st / static_cast<double>(n), md = sd / static_cast<double>(n);
  double ctd = 0, ctt = 0;
  for (const DischargePoint& p : rows) {
    if (p.discharged < lo || p.discharged > hi) continue;
    ctd += (p.time - mt) * (p.discharged - md);
    ctt += (p.time - mt) * (p.time - mt);
  }
  fit.reached = true;
  fit.rate = ctd / ctt;
  fit.mean_time = mt;
  fit.mean_discharged = md;
  fit.t_begin = t_min;
  fit.t_end = t_max;
  return fit;
}

SizeMoments uniform_size_moments(double d_min, double d_max, double density) {
  SizeMoments m;
  m.mean_diameter = 0.5 * (d_min + d_max);
  // <d^3> of the uniform distribution: (d_max^4 - d_min^4) / (4 (d_max - d_min)).
  const double mean_d3 = d_max > d_min
                             ? (std::pow(d_max, 4) - std::pow(d_min, 4)) / (4.0 * (d_max - d_min))
                             : d_min * d_min * d_min;
  m.mean_mass = density * M_PI / 6.0 * mean_d3;
  return m;
}

std::optional<SizeMoments> scene_size_moments(const Scene& s) {
  if (s.particles.kind == SourceKind::Fill) {
    return uniform_size_moments(s.particles.fill.diameter_min, s.particles.fill.diameter_max,
                                s.material.density);
  }
  if (s.particles.list.empty()) return std::nullopt;
  SizeMoments m;
  for (const ParticleInit& p : s.particles.list) {
    m.mean_diameter += p.diameter;
    m.mean_mass += s.material.density * M_PI / 6.0 * p.diameter * p.diameter * p.diameter;
  }
  m.mean_diameter /= static_cast<double>(s.particles.list.size());
  m.mean_mass /= static_cast<double>(s.particles.list.size());
  return m;
}

DischargeSummary summarize_discharge(const Scene& scene, const std::vector<DischargePoint>& rows,
                                     double initial, double bulk_density) {
  DischargeSummary d;
  d.fit = fit_discharge_rate(rows, initial, DischargeSummary::kFrom, DischargeSummary::kTo);
  d.bulk_density = bulk_density;
  d.sizes = scene_size_moments(scene);
  d.beverloo = std::numeric_limits<double>::quiet_NaN();
  if (scene.hopper && std::isfinite(bulk_density) && d.sizes) {
    d.beverloo = beverloo_rate(bulk_density, scene.hopper->orifice_diameter, *d.sizes,
                               DischargeSummary::kC, DischargeSummary::kK);
  }
  return d;
}

double beverloo_rate(double bulk_density, double orifice_diameter, const SizeMoments& sizes,
                     double C, double k, double g) {
  const double opening = orifice_diameter - k * sizes.mean_diameter;
  if (!(opening > 0) || !(sizes.mean_mass > 0)) return std::numeric_limits<double>::quiet_NaN();
  return C * bulk_density * std::sqrt(g) * std::pow(opening, 2.5) / sizes.mean_mass;
}

}  // namespace hopper
