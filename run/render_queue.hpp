// The render thread of a run (SPEC.md render.times, render.images): a small bounded job queue
// that the run hands snapshots and fields frames to, so that the simulation does not wait for
// the drawing (render/run_renders.hpp draws). VTK-free: the run links this without VTK headers.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "analysis/fields.hpp"
#include "io/run_files.hpp"
#include "render/run_renders.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// Each push copies nothing but the shared pointer; push waits while `capacity` jobs are queued.
// Failures are collected in status().errors, never thrown.
class RenderQueue {
 public:
  // stop: the run's stop flag, if any; once set the queue behaves as after cancel().
  RenderQueue(std::string run_dir, RenderSettings settings, std::size_t capacity = 4,
              const std::atomic<bool>* stop = nullptr);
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
  // A stop of the run: the jobs not begun are dropped (counted in status().cancelled), the job
  // under way ends after the image or file it is drawing, push returns at once from now on.
  // Then finish() returns within one image's or file's work. (A stopped run's missing images
  // are drawn by hopper resume.)
  void cancel();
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
  std::atomic<bool> cancelled_{false};  // read between the images of a job
  const std::atomic<bool>* stop_ = nullptr;
  bool stopping() const { return cancelled_.load() || (stop_ && stop_->load()); }
  RenderQueueStatus status_;
  std::thread thread_;
};

}  // namespace hopper
