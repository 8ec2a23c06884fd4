#include "render/run_renders.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "render/images.hpp"
#include "render/vtu_files.hpp"

namespace hopper {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Kinds and labels

bool is_particle_kind(std::string_view kind) {
  return kind == "particles" || kind == "velocity_vectors" || kind == "force_network";
}

bool is_field_kind(std::string_view kind) {
  return is_image_kind(kind) && !is_particle_kind(kind) && kind != "weighting_function";
}

std::string time_label(double discharge_time) {
  // Rounded to 1e-6, printed with six decimals, trailing zeros (and a bare point) removed.
  double t = std::round(discharge_time * 1e6) / 1e6;
  if (t == 0) t = 0;  // no "-0"
  char text[64];
  std::snprintf(text, sizeof text, "%.6f", t);
  std::string s(text);
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

// ---------------------------------------------------------------------------------------------
// Scene settings

Outline outline_from_scene(const Scene& scene) {
  Outline o;
  if (scene.hopper) {
    o.present = true;
    o.radius = scene.hopper->diameter / 2;
    o.z_bottom = 0;
    o.z_top = scene.hopper->height;
    o.has_bottom = true;
    o.orifice_radius = scene.hopper->orifice_diameter / 2;
    return o;
  }
  for (const WallDef& wall : scene.walls) {
    if (wall.type == WallType::Cylinder && !o.present) {
      o.present = true;
      o.radius = wall.radius;
      o.z_bottom = wall.z_min;
      o.z_top = wall.z_max;
    } else if (wall.type == WallType::Bottom) {
      o.has_bottom = true;
      o.z_bottom = wall.z;
      o.orifice_radius = wall.orifice_radius;
    }
  }
  if (!o.present) o.has_bottom = false;
  return o;
}

RenderSettings render_settings(const Scene& scene) {
  RenderSettings s;
  s.image.outline = outline_from_scene(scene);
  s.times = scene.render.times;
  s.images = scene.render.images;
  s.image.width = scene.render.width;
  s.image.height = scene.render.height;
  s.image.color_by = scene.render.color_by;
  s.weighting.kernel = scene.averaging.kernel;
  s.weighting.spatial_width = scene.averaging.spatial_width;
  s.weighting.temporal_width = scene.averaging.temporal_width;
  return s;
}

// ---------------------------------------------------------------------------------------------
// Drawing into a run directory

namespace {

std::string image_path(const std::string& run_dir, const std::string& kind, double t) {
  return (fs::path(run_dir) / "images" / (kind + "_" + time_label(t) + ".png")).string();
}

std::string vtu_path(const std::string& run_dir, const std::string& what, double t) {
  return (fs::path(run_dir) / (what + "_" + time_label(t) + ".vtu")).string();
}

}  // namespace

std::string render_snapshot_kind(const std::string& run_dir, const std::string& kind,
                                 const Snapshot& s, const RenderSettings& settings) {
  Image img;
  if (kind == "particles") {
    img = render_particles(s, settings.image);
  } else if (kind == "velocity_vectors") {
    img = render_velocity_vectors(s, settings.image);
  } else if (kind == "force_network") {
    img = render_force_network(s, settings.image);
  } else {
    throw RenderInputError("\"" + kind + "\" is not drawn from a snapshot");
  }
  const std::string path = image_path(run_dir, kind, s.discharge_time);
  write_png(img, path);
  return path;
}

std::string render_field_kind(const std::string& run_dir, const std::string& kind,
                              const FieldFrame& f, const RenderSettings& settings) {
  const Image img = render_field(f, kind, settings.image);
  const std::string path = image_path(run_dir, kind, f.discharge_time);
  write_png(img, path);
  return path;
}

std::string render_weighting_kind(const std::string& run_dir, double discharge_time,
                                  const RenderSettings& settings) {
  WeightingInput in = settings.weighting;
  in.discharge_time = discharge_time;
  const Image img = render_weighting_function(in, settings.image);
  const std::string path = image_path(run_dir, "weighting_function", discharge_time);
  write_png(img, path);
  return path;
}

// ---------------------------------------------------------------------------------------------
// What a run directory holds

namespace {

std::string snapshots_file(const std::string& run_dir) {
  return (fs::path(run_dir) / "snapshots.h5").string();
}
std::string fields_file(const std::string& run_dir) {
  return (fs::path(run_dir) / "fields.h5").string();
}

// The snapshots on the run's discharge clock, in order of time. Before the orifice opens a
// snapshot's discharge time is its time since the start (SPEC.md), so once it has opened the
// fill and settle snapshots would collide with the discharge's (a settle snapshot at t = 10
// against the discharge's 10): they are left out, and discharge time T and "the latest" always
// mean the discharge. The clock of a snapshot is its offset, time - discharge_time: 0 before
// the opening, the opening time after it.
std::vector<SnapshotInfo> stored_snapshots(const std::string& run_dir) {
  const std::string p = snapshots_file(run_dir);
  if (!fs::exists(p)) return {};
  std::vector<SnapshotInfo> all = list_snapshots(p);
  double offset = 0;
  for (const SnapshotInfo& i : all) offset = std::max(offset, i.time - i.discharge_time);
  std::vector<SnapshotInfo> out;
  for (const SnapshotInfo& i : all) {
    if (i.time - i.discharge_time >= offset - 1e-6) out.push_back(i);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const SnapshotInfo& a, const SnapshotInfo& b) { return a.time < b.time; });
  return out;
}

std::vector<FieldFrameInfo> stored_fields(const std::string& run_dir) {
  const std::string p = fields_file(run_dir);
  if (!fs::exists(p)) return {};
  return list_field_frames(p);
}

// The entry whose discharge time is nearest t (ties: the later one, e.g. the snapshot with
// contacts a run stores at a render time after a regular one), or the last when t is empty.
template <class Info>
const Info* nearest(const std::vector<Info>& infos, std::optional<double> t) {
  if (infos.empty()) return nullptr;
  if (!t) return &infos.back();
  const Info* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (const Info& i : infos) {
    const double d = std::abs(i.discharge_time - *t);
    if (d <= best_d) {
      best_d = d;
      best = &i;
    }
  }
  return best;
}

RenderSettings run_settings(const std::string& run_dir) {
  const fs::path scene = fs::path(run_dir) / "scene.json";
  if (!fs::exists(scene)) {
    throw RenderInputError(run_dir + ": not a run directory (no scene.json)");
  }
  try {
    return render_settings(read_run_scene(run_dir));
  } catch (const SceneError& e) {
    throw RenderInputError(run_dir + "/scene.json: not a valid scene: " + e.what());
  }
}

const SnapshotInfo& nearest_snapshot(const std::string& run_dir, const std::vector<SnapshotInfo>& infos,
                                     std::optional<double> t, const std::string& what) {
  const SnapshotInfo* info = nearest(infos, t);
  if (!info) {
    throw RenderInputError(run_dir + ": no snapshots stored (snapshots.h5 missing or empty), so " +
                           what + " cannot be drawn");
  }
  return *info;
}

const FieldFrameInfo& nearest_frame(const std::string& run_dir, const std::vector<FieldFrameInfo>& infos,
                                    std::optional<double> t, const std::string& what) {
  const FieldFrameInfo* info = nearest(infos, t);
  if (!info) {
    throw RenderInputError(run_dir + ": no fields frames (fields.h5 missing or empty; " +
                           "averaging.times asks for them, or `hopper average` makes them), so " +
                           what + " cannot be drawn");
  }
  return *info;
}

// Parses KIND_T.png into (kind, T).
bool parse_image_name(const std::string& name, std::string& kind, double& t) {
  if (name.size() < 5 || name.substr(name.size() - 4) != ".png") return false;
  const std::string stem = name.substr(0, name.size() - 4);
  std::size_t best = 0;
  for (std::string_view k : kImageKinds) {
    if (stem.size() > k.size() + 1 && stem.compare(0, k.size(), k) == 0 && stem[k.size()] == '_' &&
        k.size() > best) {
      best = k.size();
      kind = k;
    }
  }
  if (best == 0) return false;
  const std::string label = stem.substr(best + 1);
  char* end = nullptr;
  t = std::strtod(label.c_str(), &end);
  return end != label.c_str() && *end == '\0';
}

void sort_unique(std::vector<double>& v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
}

}  // namespace

RunFrames list_run_frames(const std::string& run_dir) {
  RunFrames out;
  for (const SnapshotInfo& i : stored_snapshots(run_dir)) out.snapshots.push_back(i.discharge_time);
  for (const FieldFrameInfo& i : stored_fields(run_dir)) out.fields.push_back(i.discharge_time);
  sort_unique(out.snapshots);
  sort_unique(out.fields);
  const fs::path images = fs::path(run_dir) / "images";
  if (fs::is_directory(images)) {
    for (const fs::directory_entry& e : fs::directory_iterator(images)) {
      std::string kind;
      double t = 0;
      if (e.is_regular_file() && parse_image_name(e.path().filename().string(), kind, t)) {
        out.images[kind].push_back(t);
      }
    }
  }
  for (auto& [kind, times] : out.images) sort_unique(times);
  return out;
}

std::string ensure_run_image(const std::string& run_dir, const std::string& kind,
                             std::optional<double> t, PlotFrame* frame) {
  if (frame) *frame = PlotFrame{};
  if (!is_image_kind(kind)) {
    std::string known;
    for (std::string_view k : kImageKinds) known += (known.empty() ? "" : ", ") + std::string(k);
    throw RenderInputError("unknown image kind \"" + kind + "\" (one of " + known + ")");
  }
  const RenderSettings settings = run_settings(run_dir);
  if (is_particle_kind(kind)) {
    const std::vector<SnapshotInfo> infos = stored_snapshots(run_dir);
    const SnapshotInfo& info = nearest_snapshot(run_dir, infos, t, kind);
    const std::string path = image_path(run_dir, kind, info.discharge_time);
    if (fs::exists(path)) return path;
    return render_snapshot_kind(run_dir, kind, read_snapshot(snapshots_file(run_dir), info.key),
                                settings);
  }
  if (is_field_kind(kind)) {
    const std::vector<FieldFrameInfo> infos = stored_fields(run_dir);
    const FieldFrameInfo& info = nearest_frame(run_dir, infos, t, kind);
    const std::string path = image_path(run_dir, kind, info.discharge_time);
    if (fs::exists(path)) {
      // The pixel map needs the grid and the density only.
      if (frame) {
        const FieldSelection density{true, false, false, false, false, false};
        *frame = field_image_frame(read_field_frame(fields_file(run_dir), info.key, &density).frame,
                                   settings.image);
      }
      return path;
    }
    const FieldFrame f = read_field_frame(fields_file(run_dir), info.key).frame;
    if (frame) *frame = field_image_frame(f, settings.image);
    return render_field_kind(run_dir, kind, f, settings);
  }
  // weighting_function: from the settings alone, labelled with the stored time nearest t
  // (fields frames first, then snapshots), or t itself when nothing is stored.
  double when = t.value_or(0);
  const std::vector<FieldFrameInfo> frames = stored_fields(run_dir);
  if (const FieldFrameInfo* f = nearest(frames, t)) {
    when = f->discharge_time;
  } else {
    const std::vector<SnapshotInfo> snaps = stored_snapshots(run_dir);
    if (const SnapshotInfo* s = nearest(snaps, t)) when = s->discharge_time;
  }
  const std::string path = image_path(run_dir, kind, when);
  if (fs::exists(path)) return path;
  return render_weighting_kind(run_dir, when, settings);
}

std::string ensure_run_vtu(const std::string& run_dir, const std::string& what,
                           std::optional<double> t) {
  if (what != "particles" && what != "contacts" && what != "fields") {
    throw RenderInputError("unknown VTK file \"" + what +
                           "\" (one of particles, contacts, fields)");
  }
  if (!fs::is_directory(run_dir)) throw RenderInputError(run_dir + ": no such run directory");
  std::string path;
  if (what == "fields") {
    const std::vector<FieldFrameInfo> infos = stored_fields(run_dir);
    const FieldFrameInfo& info = nearest_frame(run_dir, infos, t, "fields.vtu");
    path = vtu_path(run_dir, what, info.discharge_time);
    if (!fs::exists(path)) {
      write_fields_vtu(read_field_frame(fields_file(run_dir), info.key).frame, path);
    }
  } else {
    const std::vector<SnapshotInfo> infos = stored_snapshots(run_dir);
    const SnapshotInfo& info = nearest_snapshot(run_dir, infos, t, what + ".vtu");
    path = vtu_path(run_dir, what, info.discharge_time);
    if (!fs::exists(path)) {
      const Snapshot s = read_snapshot(snapshots_file(run_dir), info.key);
      if (what == "particles") {
        write_particles_vtu(s, path);
      } else {
        write_contacts_vtu(s, path);
      }
    }
  }
  update_pvd(run_dir, what);
  return path;
}

}  // namespace hopper
