// The service's one render thread: it owns the off-screen (OSMesa) context that render/ makes
// for the thread that draws (render/run_renders.hpp), and draws images and writes VTK files on
// demand, one job at a time, in order. A request queues a job and waits on its future.
//
// A job holds its run's files lock shared while it draws, so a delete of the run waits for it;
// a job whose run was deleted before it began fails with RenderInputError (the request's 404).
#pragma once

#include <condition_variable>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "render/image.hpp"
#include "server/run_manager.hpp"

namespace hopper::server {

// A file a job made or found: its path, and for a field image its pixel map (width 0 otherwise).
struct RenderedFile {
  std::string path;
  PlotFrame frame;
};

class RenderWorker {
 public:
  enum class What { Image, Vtu };

  explicit RenderWorker(std::size_t max_jobs = 64);
  ~RenderWorker();  // stop()
  RenderWorker(const RenderWorker&) = delete;
  RenderWorker& operator=(const RenderWorker&) = delete;

  // Queues ensure_run_image(run->dir, kind, t) (What::Image) or ensure_run_vtu(run->dir, kind,
  // t). The future gives the file (its path; for a field image its pixel map), or throws what the render call threw
  // (RenderInputError when the run has nothing to draw it from, or was deleted). Throws
  // ServiceError 503 when max_jobs are waiting or the worker has stopped.
  std::future<RenderedFile> submit(std::shared_ptr<Run> run, What what, std::string kind,
                                   std::optional<double> t);

  // Finishes the job at hand; the waiting ones fail with ServiceError 503. Idempotent.
  void stop();
  // The same without waiting: requests waiting on queued jobs are answered at once (503).
  void request_stop();

  std::size_t jobs_done() const;

 private:
  struct Job {
    std::shared_ptr<Run> run;
    What what;
    std::string kind;
    std::optional<double> t;
    std::promise<RenderedFile> done;
  };
  void loop();

  const std::size_t max_jobs_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  bool stopping_ = false;
  std::size_t done_ = 0;
  std::thread thread_;
};

}  // namespace hopper::server
