// The images and VTK files of a run directory (SPEC.md "A run directory"): what `hopper run`
// writes at render.times and what the service renders on demand. The one interface the rest
// of the program uses from render/.
//
// Thread safety: every function may be called from any thread; a thread that renders gets its
// own off-screen (OSMesa) context the first time. Files are written under a temporary name and
// renamed into place, so a reader never sees half a file.
#pragma once

#include <algorithm>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "analysis/fields.hpp"
#include "render/images.hpp"
#include "scene/render.hpp"
#include "scene/scene.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// What a scene's render section asks for, with the outline of its hopper and the averaging
// settings the weighting_function draws.
struct RenderSettings {
  std::vector<double> times;        // render.times, ascending, duplicates removed
  std::vector<std::string> images;  // render.images, in SPEC.md's order
  ImageOptions image;               // width, height, color_by, outline
  WeightingInput weighting;         // averaging.kernel, spatial_width, temporal_width
  bool wants(std::string_view kind) const {
    return std::find(images.begin(), images.end(), kind) != images.end();
  }
};
RenderSettings render_settings(const Scene& scene);
// The walls of a scene in the r-z plane: `hopper`, or a cylinder and bottom of `walls`.
Outline outline_from_scene(const Scene& scene);

// RUN_DIR/images/KIND_T.png from in-memory data, T = time_label(discharge time); returns the
// path. Throws RenderInputError (the data lacks what the kind needs) or std::runtime_error.
std::string render_snapshot_kind(const std::string& run_dir, const std::string& kind,
                                 const Snapshot& s, const RenderSettings& settings);
std::string render_field_kind(const std::string& run_dir, const std::string& kind,
                              const FieldFrame& f, const RenderSettings& settings);
std::string render_weighting_kind(const std::string& run_dir, double discharge_time,
                                  const RenderSettings& settings);

// A run directory lacks what an image or file needs (no snapshot, no contacts stored, no
// fields frame, an unknown kind). The message says what is missing and where.
struct RenderInputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// SPEC.md's image kinds, in SPEC.md's order: kImageKinds, image_kinds() and is_image_kind
// (scene/render.hpp).
// The kinds drawn from a snapshot (particles, velocity_vectors, force_network), from the
// averaging settings alone (weighting_function), or from a fields frame (the others).
bool is_particle_kind(std::string_view kind);
bool is_field_kind(std::string_view kind);

// T in file names (KIND_T.png, particles_T.vtu): the discharge time rounded to 1e-6 and printed
// without trailing zeros ("60", "60.5", "0.25").
std::string time_label(double discharge_time);

// What a run directory holds, by discharge time, each list ascending.
struct RunFrames {
  std::vector<double> snapshots;                        // snapshots.h5
  std::vector<double> fields;                           // fields.h5 frames
  std::map<std::string, std::vector<double>> images;    // images/KIND_T.png present, by kind
};
RunFrames list_run_frames(const std::string& run_dir);

// images/KIND_T.png for the stored time nearest t (the latest when t is empty), rendered now
// unless the file is already there; returns its path. Particle kinds use the nearest snapshot,
// field kinds the nearest fields frame, weighting_function the scene's averaging settings.
// With `frame`, a field kind's pixel map is stored there (field_image_frame: what a click on
// the image needs to find its r and z); other kinds leave it with width 0. Throws
// RenderInputError when the run has nothing to draw it from.
std::string ensure_run_image(const std::string& run_dir, const std::string& kind,
                             std::optional<double> t, PlotFrame* frame = nullptr);

// particles_T.vtu, contacts_T.vtu or fields_T.vtu (what = "particles", "contacts", "fields")
// for the stored time nearest t (latest when empty), written now unless already there, and
// the .pvd collection of that kind updated; returns the .vtu's path. Throws RenderInputError
// as above.
std::string ensure_run_vtu(const std::string& run_dir, const std::string& what,
                           std::optional<double> t);

}  // namespace hopper
