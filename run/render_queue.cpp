#include "run/render_queue.hpp"

#include <chrono>
#include <filesystem>

#include "render/vtu_files.hpp"

namespace hopper {

RenderQueue::RenderQueue(std::string run_dir, RenderSettings settings, std::size_t capacity,
                         const std::atomic<bool>* stop)
    : run_dir_(std::move(run_dir)),
      settings_(std::move(settings)),
      capacity_(std::max<std::size_t>(1, capacity)),
      stop_(stop) {
  thread_ = std::thread([this] { run(); });
}

RenderQueue::~RenderQueue() { finish(); }

void RenderQueue::push(std::function<void()> job) {
  using clock = std::chrono::steady_clock;
  std::unique_lock lk(m_);
  const auto started = clock::now();
  // Polled: a stop of the run ends the wait (the job is then dropped).
  while (!changed_.wait_for(lk, std::chrono::milliseconds(50),
                            [&] { return jobs_.size() < capacity_ || closing_; })) {
    if (stopping()) break;
  }
  status_.wait_seconds += std::chrono::duration<double>(clock::now() - started).count();
  if (closing_ || stopping()) {
    ++status_.cancelled;
    return;
  }
  jobs_.push_back(std::move(job));
  status_.queued = jobs_.size() + (busy_ ? 1 : 0);
  changed_.notify_all();
}

void RenderQueue::attempt(const std::string& what, double t, const std::function<void()>& work) {
  if (stopping()) return;
  try {
    work();
  } catch (const std::exception& e) {
    std::lock_guard lk(m_);
    status_.errors.push_back(what + " at " + time_label(t) + ": " + e.what());
  }
}

void RenderQueue::push_snapshot(std::shared_ptr<const Snapshot> s) {
  push([this, s = std::move(s)] {
    const double t = s->discharge_time;
    for (const std::string& kind : settings_.images) {
      if (!is_particle_kind(kind) && kind != "weighting_function") continue;
      attempt(kind, t, [&] {
        if (kind == "weighting_function") {
          render_weighting_kind(run_dir_, t, settings_);
        } else {
          render_snapshot_kind(run_dir_, kind, *s, settings_);
        }
        std::lock_guard lk(m_);
        ++status_.images_written;
      });
    }
    const auto vtu = [&](const std::string& what, auto write) {
      attempt(what + ".vtu", t, [&] {
        write((std::filesystem::path(run_dir_) / (what + "_" + time_label(t) + ".vtu")).string());
        update_pvd(run_dir_, what);
        std::lock_guard lk(m_);
        ++status_.files_written;
      });
    };
    vtu("particles", [&](const std::string& p) { write_particles_vtu(*s, p); });
    if (s->has_contacts) vtu("contacts", [&](const std::string& p) { write_contacts_vtu(*s, p); });
  });
}

void RenderQueue::push_fields(std::shared_ptr<const FieldFrame> f) {
  push([this, f = std::move(f)] {
    const double t = f->discharge_time;
    for (const std::string& kind : settings_.images) {
      if (!is_field_kind(kind)) continue;
      attempt(kind, t, [&] {
        render_field_kind(run_dir_, kind, *f, settings_);
        std::lock_guard lk(m_);
        ++status_.images_written;
      });
    }
    attempt("fields.vtu", t, [&] {
      write_fields_vtu(*f, (std::filesystem::path(run_dir_) / ("fields_" + time_label(t) + ".vtu")).string());
      update_pvd(run_dir_, "fields");
      std::lock_guard lk(m_);
      ++status_.files_written;
    });
  });
}

void RenderQueue::run() {
  using clock = std::chrono::steady_clock;
  for (;;) {
    std::function<void()> job;
    {
      std::unique_lock lk(m_);
      changed_.wait(lk, [&] { return !jobs_.empty() || closing_; });
      if (stopping()) {  // the run was stopped: what is queued is dropped
        status_.cancelled += static_cast<int>(jobs_.size());
        jobs_.clear();
      }
      if (jobs_.empty()) break;  // closing, and nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
      busy_ = true;
      changed_.notify_all();
    }
    const auto started = clock::now();
    try {
      job();
    } catch (const std::exception& e) {
      std::lock_guard lk(m_);
      status_.errors.push_back(std::string("render job: ") + e.what());
    }
    std::lock_guard lk(m_);
    busy_ = false;
    status_.busy_seconds += std::chrono::duration<double>(clock::now() - started).count();
    status_.queued = jobs_.size();
    changed_.notify_all();
  }
  std::lock_guard lk(m_);
  status_.done = true;
  status_.queued = 0;
}

void RenderQueue::finish() {
  {
    std::lock_guard lk(m_);
    closing_ = true;
    changed_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

void RenderQueue::cancel() {
  cancelled_.store(true);
  std::lock_guard lk(m_);
  status_.cancelled += static_cast<int>(jobs_.size());
  jobs_.clear();
  closing_ = true;
  status_.queued = busy_ ? 1 : 0;
  changed_.notify_all();
}

RenderQueueStatus RenderQueue::status() const {
  std::lock_guard lk(m_);
  return status_;
}

}  // namespace hopper
