// The scene's `render` section (SPEC.md): which images and VTK files a run draws while it runs,
// and the one list of image kinds (the paper's figures) that the scene, render/, the service
// and the dashboard (through GET /api/image_kinds) share.
#pragma once

#include <algorithm>
#include <array>
#include <string>
#include <string_view>
#include <vector>

namespace hopper {

// SPEC.md's image kinds, in SPEC.md's order: particles (Fig. 1), velocity_vectors (Fig. 2),
// force_network (Fig. 3), weighting_function (Fig. 4), density (Fig. 7), velocity_field
// (Fig. 8), stress_zz, stress_rr, stress_rz (Fig. 9), couple_stress_rtheta,
// couple_stress_ztheta (Fig. 10).
inline constexpr std::array<std::string_view, 11> kImageKinds = {
    "particles", "velocity_vectors",     "force_network",       "weighting_function",
    "density",   "velocity_field",       "stress_zz",           "stress_rr",
    "stress_rz", "couple_stress_rtheta", "couple_stress_ztheta"};

// kImageKinds as strings (for JSON answers and loops that build names).
inline const std::vector<std::string>& image_kinds() {
  static const std::vector<std::string> kinds(kImageKinds.begin(), kImageKinds.end());
  return kinds;
}

inline bool is_image_kind(std::string_view kind) {
  return std::find(kImageKinds.begin(), kImageKinds.end(), kind) != kImageKinds.end();
}

// What `particles` can be coloured by (render.color_by).
inline constexpr std::array<std::string_view, 8> kColorBy = {
    "speed", "velocity_x", "velocity_y", "velocity_z", "angular_speed", "radius", "height", "id"};

struct RenderDef {
  std::vector<double> times;        // discharge times, ascending, without duplicates [sqrt(d/g)]
  std::vector<std::string> images;  // kinds drawn at each time, in kImageKinds order
  int width = 1024, height = 768;   // [pixels], each in [16, 8192]
  std::string color_by = "speed";   // one of kColorBy (checked when drawn)

  bool wants(std::string_view kind) const {
    return std::find(images.begin(), images.end(), kind) != images.end();
  }
  bool operator==(const RenderDef&) const = default;
};

}  // namespace hopper
