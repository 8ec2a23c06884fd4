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
  if (!std::isfinite(a) || !std::isfinite(b)) return a == b;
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

namespace {

// Whether b is later than a by more than the tolerance of same_time.
bool later(double b, double a) { return b > a && !same_time(a, b); }

}  // namespace

SamplePlan::SamplePlan(std::vector<double> times, const AveragingSettings& s, double every,
                       double until)
    : interval_(s.sample_interval),
      half_width_(support_of(s)),
      listed_(std::move(times)),
      every_(every),
      until_(until) {
  if (!(interval_ > 0) || !std::isfinite(interval_)) {
    throw std::invalid_argument("averaging.sample_interval must be > 0");
  }
  for (double t : listed_) {
    if (!std::isfinite(t) || t < 0) {
      throw std::invalid_argument("averaging.times must be >= 0, got " + std::to_string(t));
    }
  }
  if (!std::isfinite(every_) || every_ < 0) {
    throw std::invalid_argument("averaging.every must be > 0, got " + std::to_string(every_));
  }
  if (std::isnan(until_)) throw std::invalid_argument("SamplePlan: until is NaN");
  std::sort(listed_.begin(), listed_.end());
  listed_.erase(std::unique(listed_.begin(), listed_.end(), same_time), listed_.end());
  half_count_ = static_cast<int>(std::floor(half_width_ / interval_ + 1e-9));
}

SamplePlan::SamplePlan(const AveragingSettings& s, double until)
    : SamplePlan(s.times, s, s.every, until) {}

std::optional<SamplePlan::Frame> SamplePlan::generate() {
  std::optional<double> listed;
  if (next_listed_ < listed_.size()) listed = listed_[next_listed_];
  std::optional<double> periodic;
  if (every_ > 0) {
    const double t = static_cast<double>(next_every_) * every_;
    if (!later(t, until_)) periodic = t;
  }
  if (!listed && !periodic) return std::nullopt;
  Frame f;
  if (listed && periodic && same_time(*listed, *periodic)) {
    f = {*listed, true};  // one frame, at the listed time
    ++next_listed_;
    ++next_every_;
  } else if (listed && (!periodic || *listed < *periodic)) {
    f = {*listed, true};
    ++next_listed_;
  } else {
    f = {*periodic, false};
    ++next_every_;
  }
  return f;
}

const SamplePlan::Frame* SamplePlan::frame(std::size_t f) {
  if (f < base_) throw std::logic_error("SamplePlan: frame asked for after its release");
  while (base_ + cache_.size() <= f) {
    std::optional<Frame> next = generate();
    if (!next) return nullptr;
    cache_.push_back(*next);
  }
  return &cache_[f - base_];
}

void SamplePlan::release_before(std::size_t f) {
  while (base_ < f) {
    if (cache_.empty()) {
      // Not generated yet: generate and drop, so that the generator is past it too.
      if (!generate()) {
        base_ = f;
        return;
      }
    } else {
      cache_.pop_front();
    }
    ++base_;
  }
}

void SamplePlan::end_every_at(double until) {
  if (!(until < until_)) return;
  until_ = until;
  // Generated already: frames of `every` alone past it go (listed ones stay, in order).
  std::deque<Frame> kept;
  for (const Frame& f : cache_) {
    if (f.listed || !later(f.time, until_)) kept.push_back(f);
  }
  cache_ = std::move(kept);
}

std::optional<double> SamplePlan::next_target(double after) {
  const double dt = interval_;
  // Frames whose last grid time is not later than `after` are done.
  while (const Frame* f = frame(base_)) {
    if (later(f->time + half_count_ * dt, after)) break;
    release_before(base_ + 1);
  }
  std::optional<double> best;
  for (std::size_t f = base_;; ++f) {
    const Frame* fr = frame(f);
    if (fr == nullptr) break;
    const double T = fr->time;
    // Later frames start later still.
    if (best && T - half_count_ * dt > *best) break;
    // The first k whose grid time is later than `after` and >= 0.
    int k = -half_count_;
    if (later(after, T - half_count_ * dt) || same_time(after, T - half_count_ * dt)) {
      k = static_cast<int>(std::floor((after - T) / dt)) - 1;
      k = std::max(k, -half_count_);
      while (k <= half_count_ && !later(T + k * dt, after)) ++k;
    }
    while (k <= half_count_ && T + k * dt < 0 && !same_time(T + k * dt, 0)) ++k;
    if (k > half_count_) continue;
    const double t = std::max(T + k * dt, 0.0);
    if (!best || t < *best) best = t;
  }
  return best;
}

std::size_t SamplePlan::frames() const {
  if (!bounded()) throw std::logic_error("SamplePlan: an unbounded plan has no frame count");
  std::size_t n = listed_.size();
  if (!(every_ > 0) || until_ < 0) return n;
  // The multiples 0 .. N of every up to until, less those coinciding with a listed time. (More
  // than 1e15 frames: reported as the most a size_t holds.)
  const double quotient = std::floor(until_ / every_);
  if (!(quotient < 1e15)) return std::numeric_limits<std::size_t>::max();
  auto last = static_cast<std::int64_t>(quotient);
  while (!later(static_cast<double>(last + 1) * every_, until_)) ++last;
  while (last >= 0 && later(static_cast<double>(last) * every_, until_)) --last;
  if (last < 0) return n;
  n += static_cast<std::size_t>(last + 1);
  for (double t : listed_) {
    const double m = std::round(t / every_);
    if (m >= 0 && m <= static_cast<double>(last) && same_time(t, m * every_)) --n;
  }
  return n;
}

std::vector<double> SamplePlan::frame_times() const {
  if (!bounded()) throw std::logic_error("SamplePlan: an unbounded plan has no list of frames");
  SamplePlan copy = *this;
  std::vector<double> out;
  for (std::size_t f = base_;; ++f) {
    const Frame* fr = copy.frame(f);
    if (fr == nullptr) break;
    out.push_back(fr->time);
    copy.release_before(f + 1);
  }
  return out;
}

std::vector<double> SamplePlan::targets() const {
  if (!bounded()) throw std::logic_error("SamplePlan: an unbounded plan has no list of targets");
  SamplePlan copy = *this;
  std::vector<double> out;
  for (std::optional<double> t = copy.next_target(-INFINITY); t; t = copy.next_target(*t)) {
    out.push_back(*t);
  }
  return out;
}

// ---- Replays ------------------------------------------------------------------------------

std::vector<std::size_t> select_stored_samples(const SamplePlan& plan,
                                               const std::vector<double>& times) {
  std::vector<std::size_t> picked;
  const double tol = plan.interval() / 2;
  std::size_t k = 0;
  SamplePlan grid = plan;  // walked through once, one sample time at a time
  for (std::optional<double> t = grid.next_target(-INFINITY); t; t = grid.next_target(*t)) {
    const double target = *t;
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
      plan_(opt_.times, opt_.settings, opt_.every, opt_.until),
      tolerance_(opt_.match_tolerance > 0 ? opt_.match_tolerance : plan_.interval() / 2) {
  if (opt_.queue_capacity < 1) opt_.queue_capacity = 1;
  // Unbounded (every without until): the listed times only, until finish knows the end.
  SamplePlan listed(opt_.times, opt_.settings);
  const std::size_t requested = plan_.bounded() ? plan_.frames() : listed.frames();
  status_.frames_requested =
      static_cast<int>(std::min<std::size_t>(requested, std::numeric_limits<int>::max()));
  // Frames before first_frame are written already (a resumed run).
  next_frame_ = opt_.first_frame;
  if (next_frame_ > 0) plan_.release_before(next_frame_);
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

void Averager::finish(const std::function<void()>& on_wait, double period,
                      std::optional<double> end) {
  {
    std::lock_guard lk(m_);
    closed_ = true;
    end_ = end;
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
  cancel_.store(true);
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
    // Closed: the windows still open, cut by the end of the run; frames of `every` alone only up
    // to the end of the discharge.
    double end = 0;
    {
      std::lock_guard lk(m_);
      end = end_.value_or(std::isfinite(last_pushed_) ? last_pushed_ : 0.0);
    }
    plan_.end_every_at(end + tolerance_);
    for (; plan_.frame(next_frame_) != nullptr; ++next_frame_) {
      if (std::lock_guard lk(m_); abandon_) break;
      emit(next_frame_);
      plan_.release_before(next_frame_ + 1);
    }
    held_.clear();
    {
      std::lock_guard lk(m_);
      if (!abandon_) status_.frames_requested = status_.frames_written + status_.frames_skipped;
    }
  } catch (const FrameCancelled&) {
    // stop(): abandoned, not failed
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

bool Averager::needed(double t) {
  const double dt = plan_.interval();
  for (std::size_t f = next_frame_;; ++f) {
    const SamplePlan::Frame* fr = plan_.frame(f);
    if (fr == nullptr) break;
    if (plan_.first_time(f) - tolerance_ > t) break;  // later windows start later still
    if (plan_.last_time(f) + tolerance_ < t) continue;
    const double k = std::clamp(std::round((t - fr->time) / dt),
                                static_cast<double>(-plan_.half_count()),
                                static_cast<double>(plan_.half_count()));
    if (std::abs(t - plan_.grid_time(f, static_cast<int>(k))) <= tolerance_) return true;
  }
  return false;
}

std::optional<double> Averager::nearest_grid_time(double x) {
  const double dt = plan_.interval();
  std::optional<double> best;
  for (std::size_t f = next_frame_;; ++f) {
    const SamplePlan::Frame* fr = plan_.frame(f);
    if (fr == nullptr || plan_.first_time(f) - dt > x) break;
    const double k = std::clamp(std::round((x - fr->time) / dt),
                                static_cast<double>(-plan_.half_count()),
                                static_cast<double>(plan_.half_count()));
    // Grid times before the discharge are not sampled.
    const double g = std::max(plan_.grid_time(f, static_cast<int>(k)), 0.0);
    if (!best || std::abs(x - g) < std::abs(x - *best)) best = g;
  }
  return best;
}

void Averager::take(std::shared_ptr<const Snapshot> s) {
  const double t = s->discharge_time;
  if (needed(t)) {
    // One sample per grid time, the nearest: whatever the feed, a window holds at most 2K + 1.
    const std::optional<double> g = nearest_grid_time(t);
    const std::optional<double> g_back =
        held_.empty() ? std::nullopt : nearest_grid_time(held_.back()->discharge_time);
    if (g && g_back && same_time(*g, *g_back)) {
      if (std::abs(t - *g) < std::abs(held_.back()->discharge_time - *g)) {
        held_.back() = std::move(s);
      }
    } else {
      held_.push_back(std::move(s));
    }
  }
  // Every window whose last grid time has been reached is complete.
  while (plan_.frame(next_frame_) != nullptr && t >= plan_.last_time(next_frame_) - tolerance_) {
    emit(next_frame_);
    ++next_frame_;
    plan_.release_before(next_frame_);
    if (plan_.frame(next_frame_) != nullptr) {
      const double keep_from = plan_.first_time(next_frame_) - tolerance_;
      while (!held_.empty() && held_.front()->discharge_time < keep_from) held_.pop_front();
    } else {
      held_.clear();
    }
  }
  std::lock_guard lk(m_);
  status_.held = held_.size();
  status_.frames_cached = plan_.cached_frames();
}

void Averager::emit(std::size_t f) {
  const double T = plan_.frame(f)->time;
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
  frame.fields = compute_frame(samples, opt_.settings, opt_.density, time, T, &cancel_);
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
