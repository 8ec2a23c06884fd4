// The scene's `averaging` section (SPEC.md): which continuum fields a run computes by the
// paper's space-time averaging (eq. 9-25), where, and with which kernel. A plain value with
// its defaults here and nowhere else; io/scene_json.cpp reads it from JSON (and derives the
// grid's extent from the hopper when it is not given), analysis/ computes from it.
#pragma once

#include <array>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace hopper {

// The weighting functions (analysis/kernels.hpp): the paper's S_B functions (eq. 23-25) and
// the usual alternatives. Names as in the scene: kKernelNames[static_cast<int>(kind)].
enum class KernelKind { SB, Gaussian, Lucy, Heaviside };
inline constexpr std::array<std::string_view, 4> kKernelNames = {"sb", "gaussian", "lucy",
                                                                 "heaviside"};

inline const char* kernel_name(KernelKind k) {
  return kKernelNames[static_cast<std::size_t>(k)].data();
}
// Throws std::invalid_argument for a name not in kKernelNames.
inline KernelKind kernel_from_name(std::string_view name) {
  for (std::size_t k = 0; k < kKernelNames.size(); ++k) {
    if (kKernelNames[k] == name) return static_cast<KernelKind>(k);
  }
  throw std::invalid_argument("unknown kernel \"" + std::string(name) +
                              "\" (expected sb, gaussian, lucy or heaviside)");
}

// Which fields a frame holds (averaging.fields).
struct FieldSelection {
  bool density = true;
  bool velocity = true;
  bool angular_velocity = true;
  bool stress = true;  // with its parts stress_kinetic, stress_contact, stress_wall
  bool couple_stress = true;
  bool spin_supply = true;

  // Stress, couple stress and spin supply are sums over contacts.
  bool needs_contacts() const { return stress || couple_stress || spin_supply; }
  bool operator==(const FieldSelection&) const = default;
};

// The fields by their scene names, in SPEC.md's order, and the flag each name sets.
inline constexpr std::array<std::string_view, 6> kFieldNames = {
    "density", "velocity", "angular_velocity", "stress", "couple_stress", "spin_supply"};
inline constexpr std::array<bool FieldSelection::*, 6> kFieldFlags = {
    &FieldSelection::density, &FieldSelection::velocity,      &FieldSelection::angular_velocity,
    &FieldSelection::stress,  &FieldSelection::couple_stress, &FieldSelection::spin_supply};

// The r-z grid the fields are computed on (averaging.grid). With a hopper, the scene's r_max
// defaults to its radius and z_max to its height (io/scene_json.cpp); without one, z_max to
// z_min + 10.
struct FieldGrid {
  double r_max = 10;             // [d]
  double z_min = 0, z_max = 10;  // [d]
  double spacing = 0.5;          // [d]

  // 0, spacing, ... <= r_max (+1e-9). Throws std::invalid_argument unless spacing > 0 and
  // r_max >= 0.
  std::vector<double> r() const {
    if (!(spacing > 0) || !(r_max >= 0)) {
      throw std::invalid_argument("field grid: bad r_max or spacing");
    }
    std::vector<double> out;
    for (int i = 0; i * spacing <= r_max + 1e-9; ++i) out.push_back(i * spacing);
    return out;
  }
  // z_min, z_min + spacing, ... <= z_max (+1e-9). Throws unless spacing > 0, z_max >= z_min.
  std::vector<double> z() const {
    if (!(spacing > 0) || !(z_max >= z_min)) {
      throw std::invalid_argument("field grid: bad z range or spacing");
    }
    std::vector<double> out;
    for (int i = 0; z_min + i * spacing <= z_max + 1e-9; ++i) out.push_back(z_min + i * spacing);
    return out;
  }
  bool operator==(const FieldGrid&) const = default;
};

struct AveragingSettings {
  KernelKind kernel = KernelKind::SB;
  double spatial_width = 4;      // L_p [d]
  double temporal_width = 4;     // L_t [sqrt(d/g)]; 0 = one instant
  double sample_interval = 0.5;  // between the samples the time integral uses [sqrt(d/g)]
  FieldGrid grid;
  // How the fields at each (r, z) are averaged around the axis [-]: 0 (the default) the
  // continuous average over all azimuths, the limit of many probes, computed through ring
  // kernels (analysis/fields.hpp); N >= 1 the average of N probes at theta_k = 2 pi k / N,
  // each evaluated directly; at most kMaxAzimuthalSamples.
  int azimuthal_samples = 0;
  // The paper's average of the two points theta = 0, pi (probes; azimuthal_samples unused).
  bool symmetric_two_point = false;
  FieldSelection fields;
  // The discharge times of the frames, ascending, without duplicates [sqrt(d/g)].
  std::vector<double> times;
  // Frames also at every multiple of this discharge-time interval, 0, every, 2 every, ..., up
  // to the end of the discharge (merged with `times`: a time in both is one frame; windows
  // reaching before the opening or past the end are cut and flagged, as for `times`). 0 =
  // none; when given, > 0 and at least the time step [sqrt(d/g)].
  double every = 0;

  // Whether the run computes any frame (neither times nor every: no averaging).
  bool wants_frames() const { return !times.empty() || every > 0; }

  bool operator==(const AveragingSettings&) const = default;
};

inline constexpr int kMaxAzimuthalSamples = 1'000'000'000;

}  // namespace hopper
