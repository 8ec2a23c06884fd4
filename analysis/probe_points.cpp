#include "analysis/probe_points.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hopper {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The interval [k, k + 1] of an ascending grid holding x, and the weight of k + 1; false
// outside the grid (a tolerance of 1e-9 at the ends).
bool bracket(const std::vector<double>& g, double x, std::size_t& k, double& w) {
  if (g.empty() || x < g.front() - 1e-9 || x > g.back() + 1e-9) return false;
  if (g.size() == 1) {
    k = 0;
    w = 0;
    return true;
  }
  const auto it = std::upper_bound(g.begin(), g.end(), x);
  k = static_cast<std::size_t>(
      std::clamp<std::ptrdiff_t>(it - g.begin() - 1, 0, static_cast<std::ptrdiff_t>(g.size()) - 2));
  w = std::clamp((x - g[k]) / (g[k + 1] - g[k]), 0.0, 1.0);
  return true;
}
}  // namespace

std::vector<ProbePoint> hopper_probe_points(double diameter) {
  const double s = diameter / 20.0, R = diameter / 2.0;
  return {{"axis12", 0.0, 12.0 * s},
          {"orifice", 0.0, 2.0 * s},
          {"wall12", std::max(0.0, R - 1.5), 12.0 * s},
          {"corner", std::max(0.0, R - 1.5), 1.5}};
}

const char* probe_quantity_name(ProbeQuantity q) {
  switch (q) {
    case ProbeQuantity::VelocityZ:
      return "vz";
    case ProbeQuantity::StressTrace:
      return "trT";
    case ProbeQuantity::StressZZ:
      return "Tzz";
  }
  return "?";
}

double probe_value(const FieldFrame& f, ProbeQuantity q, double r, double z) {
  const std::vector<double>* data = nullptr;
  std::size_t stride = 1;
  switch (q) {
    case ProbeQuantity::VelocityZ:
      data = f.present.velocity ? &f.velocity : nullptr;
      stride = 3;
      break;
    case ProbeQuantity::StressTrace:
    case ProbeQuantity::StressZZ:
      data = f.present.stress ? &f.stress : nullptr;
      stride = 9;
      break;
  }
  if (!data || data->size() != f.nr * f.nz * stride) return kNaN;
  std::size_t ir = 0, iz = 0;
  double wr = 0, wz = 0;
  if (!bracket(f.r, r, ir, wr) || !bracket(f.z, z, iz, wz)) return kNaN;
  const auto at = [&](std::size_t jz, std::size_t jr) {
    const double* v = data->data() + (jz * f.nr + jr) * stride;
    switch (q) {
      case ProbeQuantity::VelocityZ:
        return v[2];
      case ProbeQuantity::StressTrace:
        return v[0] + v[4] + v[8];
      case ProbeQuantity::StressZZ:
        return v[8];
    }
    return kNaN;
  };
  const std::size_t ir1 = std::min(ir + 1, f.nr - 1), iz1 = std::min(iz + 1, f.nz - 1);
  return (1 - wz) * ((1 - wr) * at(iz, ir) + wr * at(iz, ir1)) +
         wz * ((1 - wr) * at(iz1, ir) + wr * at(iz1, ir1));
}

FrameDifference compare_frames(const std::vector<double>& values,
                               const std::vector<double>& reference, double scale) {
  FrameDifference out{kNaN, kNaN, kNaN, 0};
  std::vector<double> d;
  for (std::size_t k = 0; k < std::min(values.size(), reference.size()); ++k) {
    if (std::isfinite(values[k]) && std::isfinite(reference[k]))
      d.push_back(values[k] - reference[k]);
  }
  out.frames = d.size();
  if (d.empty() || !(scale > 0)) return out;
  double sum = 0, sum2 = 0;
  for (double x : d) {
    sum += x;
    sum2 += x * x;
  }
  const double n = static_cast<double>(d.size());
  const double mean = sum / n;
  out.bias = mean / scale;
  out.rms = std::sqrt(sum2 / n) / scale;
  out.noise = std::sqrt(std::max(0.0, sum2 / n - mean * mean)) / scale;
  return out;
}

double rms_of(const std::vector<double>& values) {
  double s = 0;
  std::size_t n = 0;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    s += v * v;
    ++n;
  }
  return n ? std::sqrt(s / static_cast<double>(n)) : kNaN;
}

double mean_of(const std::vector<double>& values) {
  double s = 0;
  std::size_t n = 0;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    s += v;
    ++n;
  }
  return n ? s / static_cast<double>(n) : kNaN;
}

}  // namespace hopper
