// The averaged fields at a few named points of a hopper, and how the frames of two runs (or
// two averaging settings) differ there: what `hopper sweep` reports for the averaging knobs
// and for the bottom-corner stress.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "analysis/fields.hpp"

namespace hopper {

struct ProbePoint {
  std::string name;
  double r = 0, z = 0;  // [d], cylindrical coordinates from the orifice centre
};

// The probe points of a flat-bottomed hopper of diameter D (R = D / 2), placed as in the
// paper's hopper (D = 20) and scaled by s = D / 20 where they sit in the flow, not at a wall:
//   axis12   r = 0,       z = 12 s   plug flow on the axis (the paper's point)
//   orifice  r = 0,       z = 2 s    the converging flow above the orifice
//   wall12   r = R - 1.5, z = 12 s   next to the vertical wall, where shear is largest
//   corner   r = R - 1.5, z = 1.5    the stagnant bottom corner, where normal stresses peak
std::vector<ProbePoint> hopper_probe_points(double hopper_diameter);

enum class ProbeQuantity {
  VelocityZ,    // u_z [sqrt(g d)]
  StressTrace,  // T_rr + T_thth + T_zz [m g / d^2] (negative in compression)
  StressZZ,     // T_zz [m g / d^2]
};
const char* probe_quantity_name(ProbeQuantity q);  // "vz", "trT", "Tzz"

// The quantity at (r, z), interpolated bilinearly between the four grid points about it. NaN
// when the frame lacks the field or (r, z) lies outside the grid.
double probe_value(const FieldFrame& frame, ProbeQuantity q, double r, double z);

// Frame-by-frame differences d_k = value_k - reference_k (the same frame times), relative to a
// scale: bias = mean(d) / scale, noise = the standard deviation of d / scale, rms =
// sqrt(mean(d^2)) / scale (so rms^2 = bias^2 + noise^2). Pairs where either value is NaN are
// left out; all NaN when none is left or scale is not > 0.
struct FrameDifference {
  double bias = 0, noise = 0, rms = 0;
  std::size_t frames = 0;
};
FrameDifference compare_frames(const std::vector<double>& values,
                               const std::vector<double>& reference, double scale);

// The root mean square of the finite values (NaN when there is none).
double rms_of(const std::vector<double>& values);
// The mean of the finite values (NaN when there is none).
double mean_of(const std::vector<double>& values);

}  // namespace hopper
