#include "analysis/averager.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <utility>

#include "analysis/kernels.hpp"

namespace hopper {
namespace {

using clock_type = std::chrono::steady_clock;

// Grid times closer than this (relative to their size, at least 1) are one.
bool same_time(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(1.0, std::max(std::abs(a), std::abs(b)));
}

// The temporal kernel's support: the half-width of a window.
double support_of(const AveragingSettings& s) {
  if (s.temporal_width == 0) return 0;
  return TemporalKernel(s.kernel, s.temporal_width).support();
}

std::chrono::duration<double> seconds(double s) { return std::chrono::duration<double>(s); }

// Longest a blocked call sleeps before it looks at the stop flag again.
constexpr auto kPoll = std::chrono::milliseconds(50);

}  // namespace

// ---- SamplePlan ---------------------------------------------------------------------------

SamplePlan::SamplePlan(std::vector<double> times, const AveragingSettings& s)
    : times_(std::move(times)), interval_(s.sample_interval), half_width_(support_of(s)) {
  if (!(interval_ > 0) || !std::isfinite(interval_)) {
    throw std::invalid_argument("averaging.sample_interval must be > 0");
  }
  for (double t : times_) {
    if (!std::isfinite(t) || t < 0) {
      throw std::invalid_argument("averaging.times must be >= 0, got " + std::to_string(t));
    }
  }
  std::sort(times_.begin(), times_.end());
  times_.erase(std::unique(times_.begin(), times_.end(), same_time), times_.end());
  half_count_ = static_cast<int>(std::floor(half_width_ / interval_ + 1e-9));
  for (std::size_t f = 0; f < times_.size(); ++f) {
    for (int k = -half_count_; k <= half_count_; ++k) {
      const double t = grid_time(f, k);
      if (t >= 0 || same_time(t, 0)) targets_.push_back(std::max(t, 0.0));
    }
  }
  std::sort(targets_.begin(), targets_.end());
  targets_.erase(std::unique(targets_.begin(), targets_.end(), same_time), targets_.end());
}

// ---- Replays ------------------------------------------------------------------------------

std::vector<std::size_t> select_stored_samples(const SamplePlan& plan,
                                               const std::vector<double>& times) {
  std::vector<std::size_t> picked;
  const double tol = plan.interval() / 2;
  std::size_t k = 0;
  for (double target : plan.targets()) {
    // The first snapshot not before target - tol, then the nearest from there.
    while (k < times.size() && times[k] < target - tol) ++k;
    std::size_t best = times.size();
    for (std::size_t m = k; m < times.size() && times[m] <= target + tol; ++m) {
      if (best == times.size() || std::abs(times[m] - target) < std::abs(times[best] - target)) {
        best = m;
      }
    }
    if (best < times.size() && (picked.empty() || picked.back() != best)) picked.push_back(best);
  }
  return picked;
}

// ---- Averager -----------------------------------------------------------------------------

Averager::Averager(AveragerOptions options)
    : opt_(std::move(options)),
      plan_(opt_.times, opt_.settings),
      tolerance_(opt_.match_tolerance > 0 ? opt_.match_tolerance : plan_.interval() / 2) {
  if (opt_.queue_capacity < 1) opt_.queue_capacity = 1;
  status_.frames_requested = static_cast<int>(plan_.frames());
  next_frame_ = std::min(opt_.first_frame, plan_.frames());
  status_.frames_written = static_cast<int>(next_frame_);
  thread_ = std::thread([this] { run(); });
}

Averager::~Averager() {
  if (thread_.joinable()) stop();
}

bool Averager::needs_contacts() const {
  const FieldSelection& f = opt_.settings.fields;
  return f.stress || f.couple_stress || f.spin_supply;
}

bool Averager::stop_requested() const {
  return opt_.stop != nullptr && opt_.stop->load(std::memory_order_relaxed);
}

bool Averager::push(std::shared_ptr<const Snapshot> sample, const std::function<void()>& on_wait,
                    double period) {
  const double t = sample->discharge_time;
  std::unique_lock lk(m_);
  if (failed_) throw AveragingError(error_kind_, error_);
  if (closed_ || abandon_) return false;
  if (t < last_pushed_ && !same_time(t, last_pushed_)) {
    throw std::invalid_argument("averager: samples must come in order of discharge time (got " +
                                std::to_string(t) + " after " + std::to_string(last_pushed_) + ")");
  }
  if (queue_.size() >= opt_.queue_capacity) {
    const auto start = clock_type::now();
    auto next_report = start;
    status_.waiting = true;
    while (queue_.size() >= opt_.queue_capacity && !failed_ && !abandon_ && !stop_requested()) {
      const auto now = clock_type::now();
      if (on_wait && now >= next_report) {
        next_report = now + std::chrono::duration_cast<clock_type::duration>(seconds(period));
        lk.unlock();
        on_wait();
        lk.lock();
        continue;
      }
      clock_type::duration wait = kPoll;
      if (on_wait) wait = std::min(wait, next_report - now);
      room_.wait_for(lk, wait);
    }
    status_.waiting = false;
    status_.wait_seconds += std::chrono::duration<double>(clock_type::now() - start).count();
    if (failed_) throw AveragingError(error_kind_, error_);
    if (abandon_ || queue_.size() >= opt_.queue_capacity) return false;  // stopping
  }
  last_pushed_ = t;
  queue_.push_back(std::move(sample));
  ++status_.samples;
  status_.queued = queue_.size();
  lk.unlock();
  items_.notify_one();
  return true;
}

void Averager::finish(const std::function<void()>& on_wait, double period) {
  {
    std::lock_guard lk(m_);
    closed_ = true;
  }
  items_.notify_one();
  auto next_report =
      clock_type::now() + std::chrono::duration_cast<clock_type::duration>(seconds(period));
  for (;;) {
    std::unique_lock lk(m_);
    if (ended_.wait_for(lk, kPoll, [&] { return status_.done; })) break;
    lk.unlock();
    if (stop_requested()) {
      stop();
      return;
    }
    if (on_wait && clock_type::now() >= next_report) {
      next_report =
          clock_type::now() + std::chrono::duration_cast<clock_type::duration>(seconds(period));
      on_wait();
    }
  }
  join_thread();
  std::lock_guard lk(m_);
  if (failed_) throw AveragingError(error_kind_, error_);
}

void Averager::stop() {
  {
    std::lock_guard lk(m_);
    abandon_ = true;
    queue_.clear();
    status_.queued = 0;
  }
  items_.notify_one();
  room_.notify_all();
  join_thread();
}

void Averager::join_thread() {
  if (thread_.joinable()) thread_.join();
}

AveragerStatus Averager::status() const {
  std::lock_guard lk(m_);
  return status_;
}

void Averager::run() {
  // This thread's OpenMP team size (an ICV of the thread, so the simulation's is untouched).
  if (opt_.threads > 0) omp_set_num_threads(opt_.threads);
  try {
    for (;;) {
      std::shared_ptr<const Snapshot> s;
      {
        std::unique_lock lk(m_);
        items_.wait(lk, [&] { return !queue_.empty() || closed_ || abandon_; });
        if (abandon_ || queue_.empty()) break;  // stopped, or closed with nothing left
        s = std::move(queue_.front());
        queue_.pop_front();
        status_.queued = queue_.size();
      }
      room_.notify_one();
      if (opt_.before_sample) opt_.before_sample(*s);
      take(std::move(s));
    }
    // Closed: the windows still open, cut by the end of the run.
    for (; next_frame_ < plan_.frames(); ++next_frame_) {
      if (std::lock_guard lk(m_); abandon_) break;
      emit(next_frame_);
    }
    held_.clear();
  } catch (const std::exception& e) {
    std::lock_guard lk(m_);
    failed_ = true;
    error_ = std::string("averaging failed: ") + e.what();
    // What went wrong decides the kind; a plain exception here is a file that failed.
    const auto* f = dynamic_cast<const Failure*>(&e);
    error_kind_ = f ? f->kind : FailureKind::InputOutput;
  }
  {
    std::lock_guard lk(m_);
    status_.done = true;
    status_.held = 0;
  }
  room_.notify_all();
  ended_.notify_all();
}

bool Averager::needed(double t) const {
  const double dt = plan_.interval();
  for (std::size_t f = next_frame_; f < plan_.frames(); ++f) {
    if (plan_.first_time(f) - tolerance_ > t) break;  // later windows start later still
    if (plan_.last_time(f) + tolerance_ < t) continue;
    const double k = std::clamp(std::round((t - plan_.frame_times()[f]) / dt),
                                static_cast<double>(-plan_.half_count()),
                                static_cast<double>(plan_.half_count()));
    if (std::abs(t - plan_.grid_time(f, static_cast<int>(k))) <= tolerance_) return true;
  }
  return false;
}

void Averager::take(std::shared_ptr<const Snapshot> s) {
  const double t = s->discharge_time;
  if (needed(t)) {
    // One sample per grid time, the nearest: whatever the feed, a window holds at most 2K + 1.
    const std::vector<double>& g = plan_.targets();
    const auto nearest_target = [&](double x) {
      const auto it = std::lower_bound(g.begin(), g.end(), x);
      if (it == g.end()) return g.size() - 1;
      if (it == g.begin()) return std::size_t{0};
      const auto k = static_cast<std::size_t>(it - g.begin());
      return x - g[k - 1] <= g[k] - x ? k - 1 : k;
    };
    const std::size_t k = nearest_target(t);
    if (!held_.empty() && nearest_target(held_.back()->discharge_time) == k) {
      if (std::abs(t - g[k]) < std::abs(held_.back()->discharge_time - g[k])) {
        held_.back() = std::move(s);
      }
    } else {
      held_.push_back(std::move(s));
    }
  }
  // Every window whose last grid time has been reached is complete.
  while (next_frame_ < plan_.frames() && t >= plan_.last_time(next_frame_) - tolerance_) {
    emit(next_frame_);
    ++next_frame_;
    if (next_frame_ < plan_.frames()) {
      const double keep_from = plan_.first_time(next_frame_) - tolerance_;
      while (!held_.empty() && held_.front()->discharge_time < keep_from) held_.pop_front();
    } else {
      held_.clear();
    }
  }
  std::lock_guard lk(m_);
  status_.held = held_.size();
}

void Averager::emit(std::size_t f) {
  const double T = plan_.frame_times()[f];
  // For each grid time the held sample nearest it within the tolerance; a sample standing for
  // two grid times (samples sparser than the grid) counts once.
  std::vector<std::shared_ptr<const Snapshot>> chosen;
  bool complete = true;
  for (int k = -plan_.half_count(); k <= plan_.half_count(); ++k) {
    const double target = plan_.grid_time(f, k);
    const Snapshot* best = nullptr;
    std::shared_ptr<const Snapshot> best_ptr;
    for (const auto& h : held_) {
      const double d = std::abs(h->discharge_time - target);
      if (d <= tolerance_ && (best == nullptr || d < std::abs(best->discharge_time - target))) {
        best = h.get();
        best_ptr = h;
      }
    }
    if (best == nullptr) {
      complete = false;
      continue;
    }
    if (chosen.empty() || chosen.back() != best_ptr) chosen.push_back(std::move(best_ptr));
  }

  std::vector<double> times;
  for (const auto& c : chosen) times.push_back(c->discharge_time);
  const std::vector<double> w =
      times.empty() ? std::vector<double>{} : temporal_weights(times, T, opt_.settings);
  // Weights below 1e-12 of the largest (the edges of the S_B support, where rounding of the
  // sample time decides between 0 and 1e-40) change nothing but the count of samples.
  double largest = 0;
  for (double x : w) largest = std::max(largest, x);
  std::vector<WeightedSample> samples;
  double total = 0;
  const Snapshot* nearest = nullptr;
  for (std::size_t k = 0; k < chosen.size() && k < w.size(); ++k) {
    if (!(w[k] > 1e-12 * largest)) continue;
    samples.push_back({chosen[k], w[k]});
    total += w[k];
    if (nearest == nullptr ||
        std::abs(chosen[k]->discharge_time - T) < std::abs(nearest->discharge_time - T)) {
      nearest = chosen[k].get();
    }
  }
  if (samples.empty() || !(total > 0) || !std::isfinite(total)) {
    std::lock_guard lk(m_);
    ++status_.frames_skipped;
    return;
  }
  // The frame's time since the start: T plus the offset of the discharge clock (the time the
  // orifice opened), the same for every sample of the discharge.
  const double time = T + (nearest->time - nearest->discharge_time);
  AveragedFrame frame;
  const auto started = clock_type::now();
  frame.fields = compute_frame(samples, opt_.settings, opt_.density, time, T);
  const double took = std::chrono::duration<double>(clock_type::now() - started).count();
  {
    std::lock_guard lk(m_);
    status_.busy_seconds += took;
    status_.last_frame_seconds = took;
  }
  frame.fields.time = time;
  frame.fields.discharge_time = T;
  frame.requested_time = T;
  frame.samples = static_cast<int>(samples.size());
  frame.complete = complete;
  if (opt_.on_frame) opt_.on_frame(frame);
  std::lock_guard lk(m_);
  ++status_.frames_written;
}

}  // namespace hopper
