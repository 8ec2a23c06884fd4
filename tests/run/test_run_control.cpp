// Run control as the service uses it: pausing holds the simulation at one step and says so in
// status.json; resuming goes on from that step; stopping a paused run ends it as "stopped".
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

using namespace std::chrono_literals;

nlohmann::json long_scene() {
  return {{"name", "control"},
          {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 2.5}, {"height", 20.0}}},
          {"particles", {{"fill", {{"count", 150}, {"initial_speed", 0.5}}}}},
          {"stages", {{{"name", "fill"}, {"duration", 1.0e4}}}}};  // far longer than the test
}

// Polls `f` every 5 ms for up to `limit`; true when it became true.
template <class F>
bool eventually(F f, std::chrono::milliseconds limit = 10s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return f();
}

TEST(RunControl, PauseHoldsTheStepResumeContinuesStopEnds) {
  test::TempDir dir("hopper_control");
  std::atomic<bool> stop{false}, pause{false};
  std::mutex m;
  RunStatus last;
  RunOptions opt;
  opt.out_dir = dir.path().string();
  opt.threads = 1;
  opt.stop = &stop;
  opt.pause = &pause;
  opt.status_period = 0.05;
  opt.on_status = [&](const RunStatus& s) {
    std::lock_guard<std::mutex> lock(m);
    last = s;
  };
  const auto current = [&] {
    std::lock_guard<std::mutex> lock(m);
    return last;
  };
  RunStatus final_status;
  std::thread t([&] { final_status = run_scene(parse_scene(long_scene(), ""), opt); });

  ASSERT_TRUE(eventually([&] { return current().step > 10; })) << "the run never advanced";
  pause = true;
  // Within a fraction of a second (the bound here is generous for a loaded machine: 2 s).
  ASSERT_TRUE(eventually([&] { return current().state == RunState::Paused; }, 2000ms));
  const std::int64_t held = current().step;
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(current().step, held) << "the simulation advanced while paused";
  EXPECT_EQ(current().state, RunState::Paused);
  EXPECT_EQ(read_status(dir.path().string()).state, RunState::Paused) << "status.json says paused";
  EXPECT_EQ(read_status(dir.path().string()).step, held);

  pause = false;
  ASSERT_TRUE(eventually([&] { return current().state == RunState::Running && current().step > held; }));

  pause = true;
  ASSERT_TRUE(eventually([&] { return current().state == RunState::Paused; }, 2000ms));
  stop = true;  // stopping a paused run
  t.join();
  EXPECT_EQ(final_status.state, RunState::Stopped);
  EXPECT_EQ(read_status(dir.path().string()).state, RunState::Stopped);
}

}  // namespace
}  // namespace hopper
