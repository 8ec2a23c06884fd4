// The averaging thread: turns the snapshots a run hands over into the frames of fields.h5
// (SPEC.md `averaging`), while the simulation goes on.
//
// The samples. For each requested discharge time T (averaging.times) the time integral of
// eq. 9 is a sum over the samples at T + k dt_s, |k| <= K, with dt_s = sample_interval and
// K = floor(h / dt_s), h the temporal kernel's support (L_t for sb, lucy and heaviside, 3 L_t for
// gaussian; with L_t = 0 only k = 0). Each window has its own grid, centred on T, so that its
// weights are symmetric and T itself is a sample; windows whose grids coincide share samples.
// The SamplePlan holds these grids; a run samples at the step nearest each grid time (its
// trigger, run/outputs/averaging_output.hpp), and the replay of a finished run picks the stored
// snapshot nearest each grid time (select_stored_samples).
//
// With averaging.every the frames are also at 0, every, 2 every, ... up to the end of the
// discharge (SamplePlan: generated as they come, so that the plan holds only the frames of the
// open windows, and the run needs not know how long its discharge will last).
//
// The thread. Samples arrive through a bounded queue (Averager::push blocks while it is full: a
// sample is never dropped, the simulation waits). The averager keeps only the samples a pending
// window contains. Windows are completed in order of T: when a sample at or past the last grid
// time of the next window arrives, that frame is computed (compute_frame with temporal_weights
// of the samples' actual times) and handed to `on_frame` (which writes it), and the samples no
// later window contains are dropped. One sample per grid time is kept (the nearest), so the
// averager holds at most the 2K + 1 of the window being filled (more only where windows overlap
// with misaligned grids), plus the queue: memory does not grow with the length of the run. At
// the end (finish) the windows still open are computed from what they have, with renormalised
// weights, and flagged incomplete; a window with no sample at all is skipped. A frame is
// complete when every grid time of its window had a sample: a window reaching before the start
// of the discharge (T < h) or past the end of the run is not.
//
// The discharge clock. Samples carry their discharge time, which restarts at 0 when a stage
// opens the orifice: a run that opens it after its first stage samples only from then on
// (app/run_job.cpp), as averaging.times mean times since the opening.
//
// Threads. push, finish, stop and status are called from one thread (the simulation's);
// on_frame and before_sample run in the averager thread. No global state.
#pragma once

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "analysis/fields.hpp"
#include "scene/failure.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// The frames and their sample grids. The frame times are `times` merged with the multiples of
// `every` (0, every, 2 every, ...; every = 0: none) up to `until`, ascending, coinciding ones
// (within 1e-9) once. They are generated as they are asked for, in order, so that an unbounded
// plan (every > 0, until = infinity: a run whose end is not known in advance) holds only the
// frames from the oldest one still asked for to the newest one looked at: memory does not grow
// with the length of the run. Frames are numbered 0, 1, ... in time order; a frame before the
// last `release_before` may not be asked for again.
//
// Not thread-safe (it generates as it is read): each thread keeps its own plan (the averager
// one, the run's sample trigger another).
class SamplePlan {
 public:
  struct Frame {
    double time = 0;      // T [sqrt(d/g)]
    bool listed = false;  // in `times` (a frame of `every` alone is not)
  };

  // `times` in any order; sorted and duplicates removed here. Throws std::invalid_argument for a
  // negative or non-finite time, a negative or non-finite every, or a bad sample_interval.
  SamplePlan(std::vector<double> times, const AveragingSettings& s, double every = 0,
             double until = INFINITY);
  // s.times and s.every, up to `until`.
  SamplePlan(const AveragingSettings& s, double until);

  double interval() const { return interval_; }      // dt_s [sqrt(d/g)]
  double half_width() const { return half_width_; }  // h [sqrt(d/g)]
  int half_count() const { return half_count_; }     // K
  double every() const { return every_; }
  double until() const { return until_; }
  // Whether the number of frames is finite (no every, or a finite until).
  bool bounded() const { return !(every_ > 0) || std::isfinite(until_); }
  // Lowers `until` (never raises it): frames of `every` alone after it are dropped, also from
  // those generated already. The frames of `times` stay.
  void end_every_at(double until);

  // Frame f, generating up to it; nullptr past the last frame. f >= the last release_before.
  const Frame* frame(std::size_t f);
  // Frames before f will not be asked for again.
  void release_before(std::size_t f);
  std::size_t cached_frames() const { return cache_.size(); }  // held in memory now

  // Grid time k (|k| <= K) of frame f (which must exist): T_f + k dt_s.
  double grid_time(std::size_t f, int k) { return frame(f)->time + k * interval_; }
  double first_time(std::size_t f) { return grid_time(f, -half_count_); }
  double last_time(std::size_t f) { return grid_time(f, half_count_); }

  // The smallest grid time >= 0 of any frame that is later than `after` (by more than 1e-9
  // relative), if any: the sample times one by one, ascending, coinciding ones once. Releases
  // the frames whose grid lies wholly at or before `after`: call with non-decreasing `after`.
  std::optional<double> next_target(double after);

  // For a bounded plan (std::logic_error otherwise), computed on a copy: the number of frames,
  // their times, and every sample time (next_target from -infinity to the end).
  std::size_t frames() const;
  std::vector<double> frame_times() const;
  std::vector<double> targets() const;

 private:
  std::optional<Frame> generate();

  double interval_, half_width_;
  int half_count_;
  std::vector<double> listed_;  // ascending, unique
  double every_ = 0, until_ = INFINITY;
  std::size_t next_listed_ = 0;   // generator: the next entry of listed_
  std::int64_t next_every_ = 0;   // generator: the next multiple of every_
  std::deque<Frame> cache_;       // frames base_, base_ + 1, ...
  std::size_t base_ = 0;
};

// For a replay over stored snapshots at (non-decreasing) discharge times `times`: the indices of
// those to feed, ascending: for each grid time the nearest snapshot within dt_s / 2, once. The
// plan must be bounded when every > 0 (its until the last stored time).
std::vector<std::size_t> select_stored_samples(const SamplePlan& plan,
                                               const std::vector<double>& times);

// A frame, as handed to on_frame.
struct AveragedFrame {
  FieldFrame fields;          // time, discharge_time (= requested_time) and the arrays
  double requested_time = 0;  // T [sqrt(d/g)]
  int samples = 0;            // snapshots with a weight in the time integral (> 1e-12 of the
                              // largest)
  bool complete = true;       // every grid time of the window had a sample
};

struct AveragerStatus {
  bool waiting = false;  // the thread handing over samples is waiting for room
  // The frames asked for: with every, those up to `until` while samples come (none of them
  // when until is infinite), and those up to the end once finish has handled them all.
  int frames_requested = 0;
  int frames_written = 0;    // on_frame returned
  int frames_skipped = 0;    // windows that got no sample (the run ended before them)
  std::size_t queued = 0;    // handed over, not yet taken by the averager thread
  std::size_t held = 0;      // kept for windows not yet complete
  std::size_t frames_cached = 0;  // frame times the plan holds (those of the open windows)
  std::int64_t samples = 0;  // handed over in all
  double wait_seconds = 0;   // total time push waited for room [s]
  double busy_seconds = 0;   // wall time spent computing frames [s]
  double last_frame_seconds = 0;  // wall time of the last frame computed [s]
  bool done = false;         // the averager thread has ended
};

struct AveragerOptions {
  AveragingSettings settings;
  std::vector<double> times;           // the discharge times of the frames (averaging.times)
  // Frames also at 0, every, 2 every, ... (averaging.every; 0: none), up to `until` (the longest
  // the discharge may last, e.g. its stages' max_duration; infinity: not known) and, at the
  // end, up to the discharge time finish is given [sqrt(d/g)].
  double every = 0;
  double until = INFINITY;
  double density = 1.909859317102744;  // particle density rho_p [m/d^3], for masses
  std::size_t queue_capacity = 4;      // samples
  // How far from its grid time a sample may be and still stand for it: half the time step for
  // a run (the step nearest), dt_s / 2 for a replay. 0: dt_s / 2.
  double match_tolerance = 0;
  // Called in the averager thread with each frame, in order of T: writes it. An exception
  // stops the averager (push and finish then throw AveragingError with its message).
  std::function<void(const AveragedFrame&)> on_frame;
  // Test hook: called in the averager thread with each sample before it is used.
  std::function<void(const Snapshot&)> before_sample;
  // Polled while push and finish wait: when set, the averager abandons its work (as stop()).
  const std::atomic<bool>* stop = nullptr;
  // OpenMP threads compute_frame uses in the averager thread (0: the OpenMP default). A run
  // gives it its own thread count: the averager works in bursts between the simulation's steps.
  int threads = 0;
  // Frames before this one are already written (a resumed run): they are neither computed nor
  // given samples, and status counts them as written.
  std::size_t first_frame = 0;
};

// The averager thread failed (compute_frame or on_frame threw). what() says why.
struct AveragingError : Failure {
  AveragingError(FailureKind k, const std::string& what) : Failure(k, what) {}
};

class Averager {
 public:
  // Starts the thread. Throws std::invalid_argument for bad times or settings.
  explicit Averager(AveragerOptions options);
  // As stop() unless finish() or stop() ran.
  ~Averager();
  Averager(const Averager&) = delete;
  Averager& operator=(const Averager&) = delete;

  // Whether any frame needs contacts in its samples (stress, couple stress, spin supply).
  bool needs_contacts() const;

  // Hands one sample over; discharge times must not decrease (std::invalid_argument). Blocks
  // while the queue is full; while it waits, calls on_wait (in this thread, with no lock held)
  // when the wait begins and every `period` seconds after. Returns false, the sample not taken,
  // when the averager is stopping (the stop flag or stop()). Throws AveragingError when the
  // averager thread has failed.
  bool push(std::shared_ptr<const Snapshot> sample, const std::function<void()>& on_wait = {},
            double period = 0.5);
  // No more samples: the averager computes every window still open, as described at the top,
  // and ends. `end`: the discharge time the discharge ended at (default: the last sample's);
  // frames of `every` alone after it are not asked for. Waits for the thread, calling on_wait
  // every `period` seconds meanwhile. Throws AveragingError when the averager thread has
  // failed. A stop flag set meanwhile abandons the rest (as stop()).
  void finish(const std::function<void()>& on_wait = {}, double period = 0.5,
              std::optional<double> end = std::nullopt);
  // Abandons the samples not yet averaged and the open windows; returns when the thread has
  // ended (the frame it may be computing is cancelled within one probe's work and not
  // written). Frames already written stay.
  void stop();

  AveragerStatus status() const;

 private:
  void run();
  void take(std::shared_ptr<const Snapshot> s);
  bool needed(double t);
  // The grid time >= 0 of an open window nearest x, if any.
  std::optional<double> nearest_grid_time(double x);
  void emit(std::size_t frame);
  bool stop_requested() const;
  void join_thread();

  AveragerOptions opt_;
  SamplePlan plan_;
  double tolerance_;

  // Averager thread only.
  std::deque<std::shared_ptr<const Snapshot>> held_;  // ascending discharge time
  std::size_t next_frame_ = 0;

  mutable std::mutex m_;
  std::condition_variable items_, room_, ended_;
  std::deque<std::shared_ptr<const Snapshot>> queue_;
  AveragerStatus status_;
  double last_pushed_ = -INFINITY;
  std::optional<double> end_;  // given to finish
  bool closed_ = false, abandon_ = false, failed_ = false;
  std::string error_;
  FailureKind error_kind_ = FailureKind::InputOutput;
  // Set by stop(): the frame being computed gives up (compute_frame's cancel flag).
  std::atomic<bool> cancel_{false};
  std::thread thread_;
};

}  // namespace hopper
