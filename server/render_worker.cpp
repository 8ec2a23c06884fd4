#include "server/render_worker.hpp"

#include <filesystem>
#include <shared_mutex>

#include "render/run_renders.hpp"

namespace hopper::server {

RenderWorker::RenderWorker(std::size_t max_jobs) : max_jobs_(max_jobs) {
  thread_ = std::thread([this] { loop(); });
}

RenderWorker::~RenderWorker() { stop(); }

std::future<RenderedFile> RenderWorker::submit(std::shared_ptr<Run> run, What what,
                                               std::string kind, std::optional<double> t) {
  std::lock_guard<std::mutex> lock(m_);
  if (stopping_) throw ServiceError(503, "the service is shutting down");
  if (jobs_.size() >= max_jobs_) {
    throw ServiceError(503, std::to_string(jobs_.size()) + " render jobs are waiting; try again");
  }
  jobs_.push_back(Job{std::move(run), what, std::move(kind), t, {}});
  std::future<RenderedFile> f = jobs_.back().done.get_future();
  cv_.notify_one();
  return f;
}

void RenderWorker::loop() {
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // stopping, nothing left
      if (stopping_) {
        for (Job& j : jobs_) {
          j.done.set_exception(
              std::make_exception_ptr(ServiceError(503, "the service is shutting down")));
        }
        jobs_.clear();
        return;
      }
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    try {
      std::shared_lock<std::shared_mutex> files(job.run->files_mutex);
      if (job.run->deleted || job.run->discarded() ||
          !std::filesystem::is_directory(job.run->dir)) {
        throw RenderInputError("run " + job.run->id + " was deleted");
      }
      RenderedFile made;
      made.path = job.what == What::Image
                      ? ensure_run_image(job.run->dir, job.kind, job.t, &made.frame)
                      : ensure_run_vtu(job.run->dir, job.kind, job.t);
      job.done.set_value(std::move(made));
    } catch (...) {
      job.done.set_exception(std::current_exception());
    }
    std::lock_guard<std::mutex> lock(m_);
    ++done_;
  }
}

void RenderWorker::request_stop() {
  std::lock_guard<std::mutex> lock(m_);
  stopping_ = true;
  cv_.notify_all();
}

void RenderWorker::stop() {
  request_stop();
  if (thread_.joinable()) thread_.join();
}

std::size_t RenderWorker::jobs_done() const {
  std::lock_guard<std::mutex> lock(m_);
  return done_;
}

}  // namespace hopper::server
