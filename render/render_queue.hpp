// What a run renders while it runs (SPEC.md render.times, render.images): the scene's render
// settings, the drawing of one kind into a run directory, and the render thread with its small
// bounded job queue that `hopper run` hands snapshots and fields frames to, so that the
// simulation does not wait for the drawing. VTK-free: the run links this without VTK headers.
#pragma once

#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "analysis/fields.hpp"
#include "render/images.hpp"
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

struct RenderQueueStatus {
  std::size_t queued = 0;      // jobs waiting or being drawn
  int images_written = 0;      // PNGs
  int files_written = 0;       // .vtu files
  double busy_seconds = 0;     // wall time spent drawing and writing [s]
  double wait_seconds = 0;     // time push waited for room [s]
  std::vector<std::string> errors;  // "force_network at 10: ..." (a failure does not stop the run)
  bool done = false;
};
nlohmann::json to_json(const RenderQueueStatus& s);

// The render thread of a run. Each push copies nothing but the shared pointer; push waits while
// `capacity` jobs are queued. Failures are collected in status().errors, never thrown.
class RenderQueue {
 public:
  RenderQueue(std::string run_dir, RenderSettings settings, std::size_t capacity = 4);
  ~RenderQueue();  // finish()
  RenderQueue(const RenderQueue&) = delete;
  RenderQueue& operator=(const RenderQueue&) = delete;

  // At a render.times entry: the particle kinds asked for (and weighting_function), and
  // particles_T.vtu and contacts_T.vtu (when the snapshot has contacts), their .pvd updated.
  void push_snapshot(std::shared_ptr<const Snapshot> s);
  // A fields frame for a render.times entry: the field kinds asked for and fields_T.vtu.
  void push_fields(std::shared_ptr<const FieldFrame> f);
  // Waits until every queued job is done and ends the thread. Idempotent.
  void finish();
  RenderQueueStatus status() const;
  const RenderSettings& settings() const { return settings_; }

 private:
  void push(std::function<void()> job);
  void run();
  void attempt(const std::string& what, double t, const std::function<void()>& work);

  std::string run_dir_;
  RenderSettings settings_;
  std::size_t capacity_;
  mutable std::mutex m_;
  std::condition_variable changed_;
  std::deque<std::function<void()>> jobs_;
  bool busy_ = false, closing_ = false;
  RenderQueueStatus status_;
  std::thread thread_;
};

}  // namespace hopper
