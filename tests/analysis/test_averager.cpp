// The averaging thread (analysis/averager.hpp): the sample grids, the window and queue logic on
// hand-made samples, a run with averaging (fields.h5 frames, the simulation unchanged, a slow
// averager making the simulation wait, stop), and `hopper average` through the binary.
//
// Everything here uses one simulation thread, so that under ThreadSanitizer (.ci/run, with
// OMP_NUM_THREADS=1) only the averager's own std::thread code runs concurrently.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "analysis/averager.hpp"
#include "analysis/kernels.hpp"
#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/process.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

// ---- settings and samples made by hand ---------------------------------------------------

// A coarse grid, so that compute_frame is cheap on the hand-made samples.
AveragingSettings coarse(double temporal_width, double interval) {
  AveragingSettings s;
  s.kernel = KernelKind::SB;
  s.spatial_width = 1;
  s.temporal_width = temporal_width;
  s.sample_interval = interval;
  s.grid.r_max = 1;
  s.grid.z_min = 0;
  s.grid.z_max = 2;
  s.grid.spacing = 1;
  s.azimuthal_samples = 2;
  return s;
}

// Two resting spheres touching each other, at discharge time t (time t + 0.5).
std::shared_ptr<const Snapshot> sample_at(double t) {
  auto s = std::make_shared<Snapshot>();
  s->time = t + 0.5;
  s->discharge_time = t;
  s->id = {0, 1};
  s->radius = {0.5, 0.5};
  s->position = {{0.2, 0, 0.5}, {0.2, 0, 1.49}};
  s->velocity = {{0, 0, -0.1}, {0, 0, -0.1}};
  s->angular_velocity = {{0, 0, 0}, {0, 0, 0}};
  s->has_contacts = true;
  ContactRecord c;
  c.i = 1;
  c.j = 0;
  c.force = {0, 0, 1};
  c.normal_force = {0, 0, 1};
  c.point = {0.2, 0, 0.995};
  s->contacts = {c};
  return s;
}

// Samples on a grid of `interval` from `from` to `to` (inclusive, within 1e-9).
std::vector<double> grid_times(double from, double to, double interval) {
  std::vector<double> v;
  for (long k = 0; from + static_cast<double>(k) * interval <= to + 1e-9; ++k) {
    v.push_back(from + static_cast<double>(k) * interval);
  }
  return v;
}

// Frames as the averager hands them over, and what it had taken when it did.
struct Recorder {
  std::mutex m;
  std::vector<AveragedFrame> frames;
  std::vector<double> last_sample_at_frame;  // discharge time of the sample being processed
  double last_sample = NAN;

  AveragerOptions options(const AveragingSettings& s, std::vector<double> times) {
    AveragerOptions o;
    o.settings = s;
    o.times = std::move(times);
    o.on_frame = [this](const AveragedFrame& f) {
      std::lock_guard lk(m);
      frames.push_back(f);
      last_sample_at_frame.push_back(last_sample);
    };
    o.before_sample = [this](const Snapshot& sample) {
      std::lock_guard lk(m);
      last_sample = sample.discharge_time;
    };
    return o;
  }
};

// ---- the sample grids ---------------------------------------------------------------------

TEST(AveragerPlan, WindowGridsAndTheirUnion) {
  SamplePlan p({2, 1, 1}, coarse(0.5, 0.1));
  ASSERT_EQ(p.frames(), 2u);  // sorted, the duplicate once
  EXPECT_EQ(p.frame_times()[0], 1);
  EXPECT_EQ(p.half_count(), 5);
  EXPECT_NEAR(p.first_time(0), 0.5, 1e-12);
  EXPECT_NEAR(p.last_time(1), 2.5, 1e-12);
  // 11 + 11 grid times, 1.5 shared.
  EXPECT_EQ(p.targets().size(), 21u);

  // A window reaching before the start of the discharge keeps its grid times >= 0 only.
  const SamplePlan early({0.2}, coarse(0.5, 0.1));
  ASSERT_EQ(early.targets().size(), 8u);
  EXPECT_EQ(early.targets().front(), 0.0);

  // One instant: the requested times themselves.
  const SamplePlan instant({3, 1}, coarse(0, 0.1));
  EXPECT_EQ(instant.half_count(), 0);
  EXPECT_EQ(instant.targets(), (std::vector<double>{1, 3}));

  // The window is the temporal kernel's support: 3 standard deviations for a Gaussian.
  AveragingSettings g = coarse(0.5, 0.1);
  g.kernel = KernelKind::Gaussian;
  const SamplePlan gauss({5}, g);
  EXPECT_EQ(gauss.half_width(), TemporalKernel(KernelKind::Gaussian, 0.5).support());
  EXPECT_GT(gauss.half_count(), 5);

  EXPECT_THROW(SamplePlan({-1}, coarse(0.5, 0.1)), std::invalid_argument);
}

// averaging.every: the multiples of the interval from 0 up to `until`, merged with the listed
// times (a time in both is one frame, flagged as listed).
TEST(AveragerPlan, EveryMergesWithTheListedTimes) {
  SamplePlan p({2.5, 1, 3}, coarse(0, 0.1), 1, 3.2);
  ASSERT_TRUE(p.bounded());
  EXPECT_EQ(p.frames(), 5u);
  EXPECT_EQ(p.frame_times(), (std::vector<double>{0, 1, 2, 2.5, 3}));
  EXPECT_EQ(p.targets(), (std::vector<double>{0, 1, 2, 2.5, 3}));  // L_t = 0: T itself
  std::vector<bool> listed;
  for (std::size_t f = 0; p.frame(f) != nullptr; ++f) listed.push_back(p.frame(f)->listed);
  EXPECT_EQ(listed, (std::vector<bool>{false, true, false, true, true}));
  // A time the accumulated multiples miss by rounding is still one frame (0.1 * 3 != 0.3).
  const SamplePlan q({0.3}, coarse(0, 0.1), 0.1, 0.45);
  EXPECT_EQ(q.frames(), 5u);
  EXPECT_EQ(q.frame_times().size(), 5u);
  // until bounds the multiples (within 1e-9), not the listed times.
  EXPECT_EQ(SamplePlan({7}, coarse(0, 0.1), 2, 4).frame_times(), (std::vector<double>{0, 2, 4, 7}));
  EXPECT_EQ(SamplePlan({}, coarse(0, 0.1), 2, 4 - 1e-12).frames(), 3u);
  EXPECT_EQ(SamplePlan({}, coarse(0, 0.1), 2, -1).frames(), 0u);
  // A count beyond any run (until / every > 1e15) saturates rather than overflows.
  EXPECT_EQ(SamplePlan({}, coarse(0, 0.1), 1e-3, 1e300).frames(),
            std::numeric_limits<std::size_t>::max());
  // Windows: the grid of every frame, the shared times once.
  const SamplePlan w({}, coarse(0.5, 0.1), 1, 2);  // 0 (>= 0 only), 1, 2: 6 + 11 + 11 - 2
  EXPECT_EQ(w.targets().size(), 26u);
  EXPECT_EQ(w.targets().front(), 0.0);
  EXPECT_NEAR(w.targets().back(), 2.5, 1e-12);
  EXPECT_THROW(SamplePlan({}, coarse(0, 0.1), -1), std::invalid_argument);
  EXPECT_THROW(SamplePlan({}, coarse(0, 0.1), 1).frames(), std::logic_error);  // unbounded
}

// An unbounded plan (a run that does not know how long its discharge lasts) is made as it is
// read: over 10,000 frames it holds the frames of the open windows only.
TEST(AveragerPlan, AnUnboundedPlanHoldsOnlyItsOpenWindows) {
  SamplePlan p({}, coarse(0.5, 0.1), 0.3);  // windows of 1.0 every 0.3: 4 open at a time
  ASSERT_FALSE(p.bounded());
  std::size_t most = 0, count = 0;
  double last = -1;
  for (std::optional<double> t = p.next_target(-INFINITY); t && *t < 2500;
       t = p.next_target(*t)) {
    ASSERT_GT(*t, last + 0.05);  // ascending, each grid time once (the grid step is 0.1)
    ASSERT_NEAR(*t * 10, std::round(*t * 10), 1e-6) << *t;
    last = *t;
    ++count;
    most = std::max(most, p.cached_frames());
  }
  EXPECT_EQ(count, 25000u);  // 0, 0.1, ..., 2499.9
  EXPECT_LE(most, 7u);
}

TEST(AveragerPlan, ReplayPicksTheNearestStoredSnapshot) {
  const SamplePlan p({1}, coarse(0.2, 0.1));  // grid 0.8 .. 1.2
  std::vector<double> stored = grid_times(0, 2, 0.03);
  const std::vector<std::size_t> picked = select_stored_samples(p, stored);
  ASSERT_EQ(picked.size(), 5u);
  for (std::size_t k = 0; k < picked.size(); ++k) {
    const double target = p.targets()[k];
    for (double s : stored) {
      EXPECT_LE(std::abs(stored[picked[k]] - target), std::abs(s - target) + 1e-12);
    }
  }
  // Sparser snapshots than the grid: each within dt_s / 2 of a grid time is used once.
  const std::vector<std::size_t> sparse = select_stored_samples(p, {0.5, 0.95, 1.01, 1.6});
  EXPECT_EQ(sparse, (std::vector<std::size_t>{1, 2}));
}

// ---- the thread on hand-made samples ------------------------------------------------------

TEST(AveragerThread, FramesInOrderAsSoonAsTheirWindowIsComplete) {
  Recorder rec;
  Averager a(rec.options(coarse(0.5, 0.1), {2, 1}));
  for (double t : grid_times(0.3, 2.7, 0.1)) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish();
  ASSERT_EQ(rec.frames.size(), 2u);
  for (std::size_t f = 0; f < 2; ++f) {
    const AveragedFrame& fr = rec.frames[f];
    const double T = static_cast<double>(f + 1);
    EXPECT_EQ(fr.requested_time, T);
    EXPECT_EQ(fr.fields.discharge_time, T);
    EXPECT_NEAR(fr.fields.time, T + 0.5, 1e-12);
    EXPECT_TRUE(fr.complete);
    // 11 grid times; the S_B kernel may give the two at +-L_t no weight.
    EXPECT_GE(fr.samples, 9);
    EXPECT_LE(fr.samples, 11);
    // Computed when the sample at T + L_t arrived, not later.
    EXPECT_NEAR(rec.last_sample_at_frame[f], T + 0.5, 1e-9);
    ASSERT_EQ(fr.fields.density.size(), fr.fields.nr * fr.fields.nz);
  }
  const AveragerStatus st = a.status();
  EXPECT_EQ(st.frames_written, 2);
  EXPECT_EQ(st.samples, 25);
  EXPECT_TRUE(st.done);
}

TEST(AveragerThread, MemoryStaysBoundedOverALongRun) {
  std::vector<double> times;
  for (int k = 0; k < 40; ++k) times.push_back(0.5 + k);
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0.5, 0.1), times);
  std::atomic<std::size_t> most_held{0};
  std::atomic<Averager*> self{nullptr};
  o.before_sample = [&](const Snapshot&) {
    if (Averager* av = self.load()) most_held = std::max<std::size_t>(most_held, av->status().held);
  };
  Averager a(std::move(o));
  self = &a;
  for (double t : grid_times(0, 41, 0.05)) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish();
  EXPECT_EQ(rec.frames.size(), 40u);
  // A window of 11 grid times; the samples between them are never kept.
  EXPECT_LE(most_held.load(), 12u);
  EXPECT_GT(most_held.load(), 0u);
}

// Frames every 0.2 (and at 0.5 and 0.7) over 20 time units: 103 frames in order, each as soon as
// its window is complete, the first and last windows cut; memory bounded throughout.
TEST(AveragerThread, EveryGivesFramesToTheEndWithBoundedMemory) {
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0.2, 0.1), {0.7, 0.5});
  o.every = 0.2;
  o.until = 20;
  o.match_tolerance = 0.01;
  std::atomic<std::size_t> most_held{0}, most_cached{0};
  std::atomic<Averager*> self{nullptr};
  o.before_sample = [&](const Snapshot& s) {
    rec.last_sample = s.discharge_time;
    if (Averager* av = self.load()) {
      const AveragerStatus st = av->status();
      most_held = std::max<std::size_t>(most_held, st.held);
      most_cached = std::max<std::size_t>(most_cached, st.frames_cached);
    }
  };
  Averager a(std::move(o));
  self = &a;
  EXPECT_EQ(a.status().frames_requested, 103);  // 101 multiples of 0.2 in [0, 20], 0.5, 0.7
  for (double t : grid_times(0, 20, 0.05)) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish({}, 0.5, 20.0);
  ASSERT_EQ(rec.frames.size(), 103u);
  std::vector<double> expected;
  for (int k = 0; k <= 100; ++k) {
    expected.push_back(0.2 * k);
    if (k == 2) expected.push_back(0.5);
    if (k == 3) expected.push_back(0.7);
  }
  for (std::size_t f = 0; f < expected.size(); ++f) {
    EXPECT_NEAR(rec.frames[f].requested_time, expected[f], 1e-9) << f;
    EXPECT_EQ(rec.frames[f].complete, f != 0 && f + 1 != expected.size()) << f;
    // Written when the sample at its window's end arrived (the last at the end of the run).
    if (f + 1 < expected.size()) {
      EXPECT_NEAR(rec.last_sample_at_frame[f], expected[f] + 0.2, 1e-9) << f;
    }
  }
  const AveragerStatus st = a.status();
  EXPECT_EQ(st.frames_written, 103);
  EXPECT_EQ(st.frames_requested, 103);
  EXPECT_EQ(st.frames_skipped, 0);
  EXPECT_LE(most_held.load(), 6u);  // a window of 5 grid times, overlapping the next
  EXPECT_LE(most_cached.load(), 6u);  // 0.4 .. 0.8 and the next: the listed ones among them
}

// Without until (a bound not known), the frames of every are asked for up to the end finish
// is given, and status says how many there were once it has them all.
TEST(AveragerThread, EveryWithoutABoundEndsAtTheEndOfTheDischarge) {
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0, 0.1), {5});
  o.every = 0.5;
  o.match_tolerance = 0.0005;
  Averager a(std::move(o));
  EXPECT_EQ(a.status().frames_requested, 1);  // the listed time; the rest is not known yet
  for (double t : grid_times(0, 2.3, 0.1)) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish({}, 0.5, 2.3);
  ASSERT_EQ(rec.frames.size(), 5u);  // 0 .. 2.0; 5 got no sample
  EXPECT_NEAR(rec.frames.back().requested_time, 2.0, 1e-12);
  const AveragerStatus st = a.status();
  EXPECT_EQ(st.frames_written, 5);
  EXPECT_EQ(st.frames_skipped, 1);
  EXPECT_EQ(st.frames_requested, 6);
}

TEST(AveragerThread, WindowsCutByTheEndAreFlaggedOrSkipped) {
  Recorder rec;
  Averager a(rec.options(coarse(0.5, 0.1), {1, 2, 5, 0.2}));
  for (double t : grid_times(0, 1.7, 0.1)) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish();
  ASSERT_EQ(rec.frames.size(), 3u);
  EXPECT_EQ(rec.frames[0].requested_time, 0.2);
  EXPECT_FALSE(rec.frames[0].complete);  // its window begins before the discharge
  EXPECT_EQ(rec.frames[1].requested_time, 1);
  EXPECT_TRUE(rec.frames[1].complete);
  EXPECT_EQ(rec.frames[2].requested_time, 2);
  EXPECT_FALSE(rec.frames[2].complete);  // cut by the end: 1.5 .. 1.7 only
  EXPECT_GE(rec.frames[2].samples, 1);
  EXPECT_LE(rec.frames[2].samples, 3);
  const AveragerStatus st = a.status();
  EXPECT_EQ(st.frames_written, 3);
  EXPECT_EQ(st.frames_skipped, 1);  // T = 5 got nothing
}

TEST(AveragerThread, TemporalWidthZeroTakesOneSampleAtT) {
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0, 0.1), {1});
  o.match_tolerance = 0.0005;
  Averager a(std::move(o));
  for (double t : {0.9, 1.0, 1.1, 1.2}) ASSERT_TRUE(a.push(sample_at(t)));
  a.finish();
  ASSERT_EQ(rec.frames.size(), 1u);
  EXPECT_EQ(rec.frames[0].samples, 1);
  EXPECT_TRUE(rec.frames[0].complete);
  EXPECT_EQ(rec.last_sample_at_frame[0], 1.0);
  EXPECT_NEAR(rec.frames[0].fields.time, 1.5, 1e-12);
}

TEST(AveragerThread, AFullQueueMakesThePusherWaitAndNothingIsDropped) {
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0.2, 0.1), {0.5, 1.0});
  o.queue_capacity = 1;
  o.before_sample = [](const Snapshot&) { std::this_thread::sleep_for(15ms); };
  Averager a(std::move(o));
  int waits = 0, seen_waiting = 0;
  const std::vector<double> ts = grid_times(0.3, 1.2, 0.1);
  for (double t : ts) {
    ASSERT_TRUE(a.push(
        sample_at(t),
        [&] {
          ++waits;
          if (a.status().waiting) ++seen_waiting;
        },
        0.005));
  }
  a.finish();
  EXPECT_GT(waits, 0);
  EXPECT_EQ(seen_waiting, waits);
  const AveragerStatus st = a.status();
  EXPECT_FALSE(st.waiting);
  EXPECT_GT(st.wait_seconds, 0);
  EXPECT_EQ(st.samples, static_cast<std::int64_t>(ts.size()));
  EXPECT_EQ(st.frames_written, 2);
  EXPECT_EQ(rec.frames.size(), 2u);
  EXPECT_TRUE(rec.frames[0].complete && rec.frames[1].complete);
}

TEST(AveragerThread, TheStopFlagEndsAWaitingPush) {
  std::atomic<bool> stop{false};
  Recorder rec;
  AveragerOptions o = rec.options(coarse(0.5, 0.1), {1});
  o.queue_capacity = 1;
  o.stop = &stop;
  o.before_sample = [](const Snapshot&) { std::this_thread::sleep_for(300ms); };
  Averager a(std::move(o));
  ASSERT_TRUE(a.push(sample_at(0.5)));
  ASSERT_TRUE(a.push(sample_at(0.6)));  // the queue holds it while the first is slept on
  std::thread setter([&] {
    std::this_thread::sleep_for(50ms);
    stop = true;
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(a.push(sample_at(0.7)));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 250ms);
  setter.join();
  a.stop();
  EXPECT_TRUE(a.status().done);
  EXPECT_EQ(rec.frames.size(), 0u);
}

TEST(AveragerThread, AFailedWriteReachesTheSimulationThread) {
  AveragerOptions o;
  o.settings = coarse(0, 0.1);
  o.times = {1};
  o.on_frame = [](const AveragedFrame&) { throw std::runtime_error("fields.h5: disk full"); };
  Averager a(std::move(o));
  ASSERT_TRUE(a.push(sample_at(1)));
  try {
    a.finish();
    ADD_FAILURE() << "finish did not throw";
  } catch (const AveragingError& e) {
    EXPECT_NE(std::string(e.what()).find("disk full"), std::string::npos) << e.what();
  }
  EXPECT_THROW(a.push(sample_at(2)), AveragingError);
}

TEST(AveragerThread, SamplesOutOfOrderAreRefused) {
  Recorder rec;  // outlives the averager, whose thread calls into it
  Averager a(rec.options(coarse(0.5, 0.1), {1}));
  ASSERT_TRUE(a.push(sample_at(1)));
  EXPECT_THROW(a.push(sample_at(0.5)), std::invalid_argument);
  a.stop();
}

// ---- a run with averaging -------------------------------------------------------------------

// 300 spheres in a hopper of diameter 8: 0.5 time units filling with the orifice closed, then
// 2.7 open. Snapshots with contacts every 0.1 (on the sample grid), averaging at discharge
// times `times` over L_t = 0.5 sampled every 0.1, on a grid of 5 x 11 points.
json hopper_scene(const json& times) {
  json j = json::parse(R"({
    "name": "averaged",
    "seed": 11,
    "hopper": {"diameter": 8, "orifice_diameter": 3, "height": 25},
    "particles": {"fill": {"count": 300, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 0.5},
               {"name": "discharge", "open_orifice": true, "duration": 2.7}],
    "output": {"snapshot_interval": 0.1, "contacts": true, "series_interval": 0.1},
    "averaging": {"kernel": "sb", "spatial_width": 2, "temporal_width": 0.5,
                  "sample_interval": 0.1, "azimuthal_samples": 4,
                  "grid": {"r_max": 4, "z_min": 0, "z_max": 10, "spacing": 1}}
  })");
  j["averaging"]["times"] = times;
  return j;
}

RunStatus run_in(const fs::path& dir, const json& scene, RunOptions opt = {}) {
  opt.out_dir = dir.string();
  opt.threads = 1;
  return run_scene(parse_scene(scene, ""), opt);
}

bool same_bits(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

class AveragerRun : public ::testing::Test {
 protected:
  const test::TempDir temp_{"hopper_averager_run", test::TempDir::IfTestFailed};
  const fs::path dir_ = temp_.path();
};

TEST_F(AveragerRun, HandingOverSnapshotsDoesNotChangeTheSimulation) {
  const RunStatus with = run_in(dir_ / "with", hopper_scene({1, 2}));
  const RunStatus without = run_in(dir_ / "without", hopper_scene(json::array()));
  ASSERT_EQ(with.state, RunState::Finished) << with.error;
  ASSERT_EQ(without.state, RunState::Finished) << without.error;
  EXPECT_TRUE(fs::exists(dir_ / "with" / "fields.h5"));
  EXPECT_FALSE(fs::exists(dir_ / "without" / "fields.h5"));
  EXPECT_FALSE(without.extra.contains("averaging"));
  EXPECT_EQ(test::slurp(dir_ / "with" / "series.csv"),
            test::slurp(dir_ / "without" / "series.csv"));
  const std::string a = (dir_ / "with" / "snapshots.h5").string();
  const std::string b = (dir_ / "without" / "snapshots.h5").string();
  const std::vector<SnapshotInfo> sa = list_snapshots(a), sb = list_snapshots(b);
  ASSERT_EQ(sa.size(), sb.size());
  const Snapshot la = read_snapshot(a, sa.back().key), lb = read_snapshot(b, sb.back().key);
  EXPECT_EQ(la.id, lb.id);
  EXPECT_TRUE(same_bits(la.position, lb.position));
  EXPECT_TRUE(same_bits(la.velocity, lb.velocity));
  EXPECT_TRUE(same_bits(la.angular_velocity, lb.angular_velocity));
}

TEST_F(AveragerRun, FramesAppearWithTheirTimesAndAttributes) {
  const RunStatus st = run_in(dir_, hopper_scene({1, 2, 2.5}));
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  const std::string path = (dir_ / "fields.h5").string();
  const std::vector<FieldFrameInfo> frames = list_field_frames(path);
  ASSERT_EQ(frames.size(), 3u);
  const FieldsGrid grid = read_fields_grid(path);
  EXPECT_EQ(grid.r.size(), 5u);
  EXPECT_EQ(grid.z.size(), 11u);
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const double T = std::vector<double>{1, 2, 2.5}[f];
    const StoredFieldFrame fr = read_field_frame(path, frames[f].key);
    EXPECT_EQ(fr.frame.discharge_time, T);
    EXPECT_NEAR(fr.frame.time, T + 0.5, 1e-9);  // the orifice opened at t = 0.5
    EXPECT_EQ(fr.attributes.kernel, "sb");
    EXPECT_EQ(fr.attributes.spatial_width, 2);
    EXPECT_EQ(fr.attributes.temporal_width, 0.5);
    EXPECT_EQ(fr.attributes.sample_interval, 0.1);
    // The last window, 2.0 .. 3.0, is cut by the end of the run at 2.7.
    EXPECT_EQ(fr.attributes.complete, f < 2) << T;
    EXPECT_GE(fr.attributes.samples, f < 2 ? 9 : 5);
    ASSERT_EQ(fr.frame.density.size(), 55u);
    ASSERT_EQ(fr.frame.stress.size(), 55u * 9);
    EXPECT_TRUE(fr.frame.present.couple_stress && fr.frame.present.spin_supply);
    double mass = 0;
    for (double d : fr.frame.density) {
      EXPECT_TRUE(std::isfinite(d));
      mass += d;
    }
    EXPECT_GT(mass, 0);
  }
  const RunStatus on_disk = read_status(dir_.string());
  ASSERT_TRUE(on_disk.extra.contains("averaging"));
  const json& av = on_disk.extra["averaging"];
  EXPECT_EQ(av["frames_written"], 3);
  EXPECT_EQ(av["frames_requested"], 3);
  EXPECT_EQ(av["waiting"], false);
  EXPECT_EQ(av["done"], true);
  // 0.5 .. 3.0 every 0.1, the run ending at 2.7: 23 grid times sampled, nothing else.
  EXPECT_EQ(av["samples"], 23);
}

// averaging.every through a run: frames at 0, 0.5, ... 2.5 over the discharge of 2.7, merged
// with times (1 is in both; 1.3 shares the sample grid), the first and last windows cut;
// status.json counts them.
TEST_F(AveragerRun, EveryGivesFramesThroughTheDischarge) {
  json scene = hopper_scene({1, 1.3});
  scene["averaging"]["every"] = 0.5;
  const RunStatus st = run_in(dir_, scene);
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  const std::vector<FieldFrameInfo> frames = list_field_frames((dir_ / "fields.h5").string());
  const std::vector<double> expected = {0, 0.5, 1, 1.3, 1.5, 2, 2.5};
  ASSERT_EQ(frames.size(), expected.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    EXPECT_NEAR(frames[f].discharge_time, expected[f], 1e-9) << f;
    EXPECT_NEAR(frames[f].time, expected[f] + 0.5, 1e-9) << f;
    EXPECT_EQ(frames[f].complete, f != 0 && f + 1 != frames.size()) << f;
  }
  // Every frame keeps SPEC.md's layout.
  const StoredFieldFrame last = read_field_frame((dir_ / "fields.h5").string(), frames.back().key);
  EXPECT_EQ(last.frame.density.size(), 55u);
  EXPECT_EQ(last.frame.stress.size(), 55u * 9);
  const RunStatus on_disk = read_status(dir_.string());
  const json& av = on_disk.extra["averaging"];
  EXPECT_EQ(av["frames_requested"], 7);
  EXPECT_EQ(av["frames_written"], 7);
  EXPECT_EQ(av["frames_skipped"], 0);
  EXPECT_EQ(av["done"], true);
  // The sample grid is the multiples of 0.1 from 0 to 2.7 (every grid coincides), once each.
  EXPECT_EQ(av["samples"], 28);
}

// A discharge that ends on a condition: status.json counts the frames up to its max_duration
// while it runs, and those up to its actual end once it has ended.
TEST_F(AveragerRun, EveryWithAnUntilStageKeepsStatusTruthful) {
  json scene = hopper_scene(json::array());
  scene["averaging"]["every"] = 0.5;
  scene["averaging"]["temporal_width"] = 0;
  scene["stages"][1] = {{"name", "discharge"},
                        {"open_orifice", true},
                        {"until", {{"kinetic_energy_below", 1e9}}},
                        {"min_duration", 1.2},
                        {"max_duration", 500}};
  RunOptions opt;
  std::vector<int> requested;
  opt.on_status = [&](const RunStatus& s) {
    if (s.extra.contains("averaging")) requested.push_back(s.extra["averaging"]["frames_requested"]);
  };
  const RunStatus st = run_in(dir_, scene, opt);
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  EXPECT_NEAR(st.discharge_time, 1.2, 0.06);
  ASSERT_FALSE(requested.empty());
  EXPECT_EQ(requested.front(), 1001);  // 0 .. 500 every 0.5
  const json& av = st.extra["averaging"];
  EXPECT_EQ(av["frames_requested"], 3);  // 0, 0.5, 1
  EXPECT_EQ(av["frames_written"], 3);
  EXPECT_EQ(list_field_frames((dir_ / "fields.h5").string()).size(), 3u);
  EXPECT_EQ(read_status(dir_.string()).extra["averaging"], av);
}

// The averager holds on to its first sample until the simulation has been seen waiting (so
// that the test does not depend on which thread is faster), then takes 10 ms per sample.
TEST_F(AveragerRun, ASlowAveragerMakesTheSimulationWaitAndStatusSaysSo) {
  RunOptions opt;
  opt.averaging_queue = 1;
  opt.status_period = 0.02;
  std::atomic<bool> file_said_waiting{false};
  opt.averaging_hook = [&](const Snapshot&) {
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (!file_said_waiting && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(1ms);
    }
    std::this_thread::sleep_for(10ms);
  };
  const std::string dir = (dir_ / "slow").string();
  opt.on_status = [&](const RunStatus& s) {
    if (file_said_waiting || !s.extra.contains("averaging")) return;
    if (s.extra["averaging"]["waiting"] != true) return;
    // on_status comes right after status.json is written: the file says it too.
    const RunStatus f = read_status(dir);
    file_said_waiting = f.extra["averaging"]["waiting"] == true;
  };
  const RunStatus st = run_in(dir, hopper_scene({1, 2}), opt);
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  EXPECT_TRUE(file_said_waiting);
  const json& av = st.extra["averaging"];
  EXPECT_EQ(av["waiting"], false);
  EXPECT_GT(av["wait_seconds"].get<double>(), 0);
  EXPECT_EQ(av["samples"], 21);  // every grid time, none dropped
  EXPECT_EQ(av["frames_written"], 2);
  const std::vector<FieldFrameInfo> frames = list_field_frames(dir + "/fields.h5");
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_TRUE(frames[0].complete && frames[1].complete);
}

TEST_F(AveragerRun, StopEndsTheRunAndTheAveragerCleanly) {
  std::atomic<bool> stop{false};
  RunOptions opt;
  opt.stop = &stop;
  opt.averaging_queue = 1;
  opt.averaging_hook = [&](const Snapshot& s) {
    if (s.discharge_time > 0.8) stop = true;
    std::this_thread::sleep_for(20ms);
  };
  const auto t0 = std::chrono::steady_clock::now();
  const RunStatus st = run_in(dir_, hopper_scene({1, 2}), opt);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 20s);
  EXPECT_EQ(st.state, RunState::Stopped);
  EXPECT_LT(st.discharge_time, 1.5);
  EXPECT_EQ(st.extra["averaging"]["done"], true);
  EXPECT_EQ(list_field_frames((dir_ / "fields.h5").string()).size(), 0u);
}

// ---- hopper average -------------------------------------------------------------------------

// One finished run with averaging at [1, 2], shared by the replay tests.
class AveragerReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    temp_ = new test::TempDir("hopper_averager_replay");
    run_dir_ = temp_->path() / "run";
    const RunStatus st = run_in(run_dir_, hopper_scene({1, 2}));
    ASSERT_EQ(st.state, RunState::Finished) << st.error;
  }
  static void TearDownTestSuite() {
    delete temp_;
    temp_ = nullptr;
  }
  test::Process average(std::vector<std::string> args) {
    args.insert(args.begin(), "average");
    return test::run_hopper(args, here_.path());
  }
  static test::TempDir* temp_;
  static fs::path run_dir_;
  const test::TempDir here_{"hopper_averager_replay_case", test::TempDir::IfTestFailed};
};
test::TempDir* AveragerReplay::temp_ = nullptr;
fs::path AveragerReplay::run_dir_;

double largest_difference(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return INFINITY;
  double d = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    d = std::max(d, std::abs(a[k] - b[k]) / std::max(1.0, std::abs(a[k])));
  }
  return d;
}

// The stored snapshots are the very samples the run took (snapshots every 0.1 on the grid,
// with contacts): a replay with the run's settings gives the run's frames.
TEST_F(AveragerReplay, WithTheRunsSettingsGivesTheRunsFrames) {
  const fs::path out = here_.path() / "same";
  const test::Process p = average({run_dir_.string(), "--out", out.string()});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_NE(p.err.find("2 frames written"), std::string::npos) << p.err;
  const std::string a = (run_dir_ / "fields.h5").string(), b = (out / "fields.h5").string();
  const std::vector<FieldFrameInfo> fa = list_field_frames(a), fb = list_field_frames(b);
  ASSERT_EQ(fa.size(), 2u);
  ASSERT_EQ(fb.size(), 2u);
  for (std::size_t f = 0; f < 2; ++f) {
    const StoredFieldFrame ra = read_field_frame(a, fa[f].key), rb = read_field_frame(b, fb[f].key);
    EXPECT_EQ(ra.frame.discharge_time, rb.frame.discharge_time);
    EXPECT_EQ(ra.frame.time, rb.frame.time);
    EXPECT_EQ(ra.attributes.samples, rb.attributes.samples);
    EXPECT_TRUE(rb.attributes.complete);
    for (auto m : {&FieldFrame::density, &FieldFrame::velocity, &FieldFrame::stress,
                   &FieldFrame::couple_stress, &FieldFrame::spin_supply}) {
      EXPECT_LE(largest_difference(ra.frame.*m, rb.frame.*m), 1e-12);
    }
  }
}

TEST_F(AveragerReplay, WithOtherSettings) {
  const fs::path out = here_.path() / "other";
  const test::Process p =
      average({run_dir_.string(), "--set", "averaging.kernel=\"gaussian\"", "--set",
               "averaging.temporal_width=0.1", "--set", "averaging.times=[1.5]", "--set",
               "averaging.fields=[\"density\",\"velocity\"]", "--out", out.string()});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const std::string path = (out / "fields.h5").string();
  const std::vector<FieldFrameInfo> frames = list_field_frames(path);
  ASSERT_EQ(frames.size(), 1u);
  const StoredFieldFrame f = read_field_frame(path, frames[0].key);
  EXPECT_EQ(f.frame.discharge_time, 1.5);
  EXPECT_EQ(f.attributes.kernel, "gaussian");
  EXPECT_EQ(f.attributes.temporal_width, 0.1);
  EXPECT_TRUE(f.frame.present.velocity);
  EXPECT_FALSE(f.frame.present.stress);
  EXPECT_TRUE(f.frame.stress.empty());
  // The run's own fields.h5 is untouched.
  EXPECT_EQ(list_field_frames((run_dir_ / "fields.h5").string()).size(), 2u);
}

// hopper average honours averaging.every: up to the last stored snapshot (2.7), merged with
// times.
TEST_F(AveragerReplay, WithEvery) {
  const fs::path out = here_.path() / "every";
  const test::Process p =
      average({run_dir_.string(), "--set", "averaging.every=1", "--set", "averaging.times=[1.5]",
               "--set", "averaging.temporal_width=0", "--out", out.string()});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const std::vector<FieldFrameInfo> frames = list_field_frames((out / "fields.h5").string());
  ASSERT_EQ(frames.size(), 4u);
  const std::vector<double> expected = {0, 1, 1.5, 2};
  for (std::size_t f = 0; f < frames.size(); ++f) {
    EXPECT_NEAR(frames[f].discharge_time, expected[f], 1e-9) << f;
    EXPECT_TRUE(frames[f].complete) << f;
  }
  // every alone, without times.
  const fs::path only = here_.path() / "every_only";
  const test::Process q = average({run_dir_.string(), "--set", "averaging.every=0.5", "--set",
                                   "averaging.times=[]", "--out", only.string()});
  ASSERT_EQ(q.exit_code, 0) << q.err;
  EXPECT_EQ(list_field_frames((only / "fields.h5").string()).size(), 6u);  // 0 .. 2.5
}

TEST_F(AveragerReplay, BadSettingsNameTheKey) {
  const std::string out = (here_.path() / "bad").string();
  test::Process p = average({run_dir_.string(), "--set", "averaging.kernel=\"box\"", "--out", out});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("averaging.kernel"), std::string::npos) << p.err;
  p = average({run_dir_.string(), "--set", "averaging.grid.spacing=-1", "--out", out});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("averaging.grid.spacing"), std::string::npos) << p.err;
  p = average({run_dir_.string(), "--set", "time_step=0.002", "--out", out});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("time_step"), std::string::npos) << p.err;
  p = average({run_dir_.string(), "--set", "averaging.times=[]", "--out", out});
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("averaging.times"), std::string::npos) << p.err;
  EXPECT_FALSE(fs::exists(fs::path(out) / "fields.h5"));
  p = average({(here_.path() / "nowhere").string()});
  EXPECT_EQ(p.exit_code, 1);
  EXPECT_NE(p.err.find("not a run directory"), std::string::npos) << p.err;
}

// Snapshots stored without contacts cannot give stresses: a clear error, and the fields that
// need no contacts still can be averaged.
TEST_F(AveragerReplay, SnapshotsWithoutContacts) {
  const fs::path run = here_.path() / "no_contacts";
  fs::create_directories(run);
  fs::copy_file(run_dir_ / "scene.json", run / "scene.json");
  {
    SnapshotWriter w((run / "snapshots.h5").string());
    const std::string from = (run_dir_ / "snapshots.h5").string();
    for (const SnapshotInfo& info : list_snapshots(from)) {
      Snapshot s = read_snapshot(from, info.key);
      s.has_contacts = false;
      s.contacts.clear();
      w.append(s);
    }
  }
  test::Process p = average({run.string()});
  EXPECT_EQ(p.exit_code, 1);
  EXPECT_NE(p.err.find("no contacts"), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("output.contacts"), std::string::npos) << p.err;
  EXPECT_FALSE(fs::exists(run / "fields.h5"));
  p = average({run.string(), "--set", "averaging.fields=[\"density\",\"velocity\"]"});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_EQ(list_field_frames((run / "fields.h5").string()).size(), 2u);
}

}  // namespace
}  // namespace hopper
