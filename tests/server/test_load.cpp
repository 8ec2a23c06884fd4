// A bounded load on loopback: 32 clients poll a run's status for 3 s while it advances. Every
// request must be answered; the latency percentiles and the run's speed with and without the
// load are printed (the machine is shared, so only loose bounds are asserted; the figures to
// compare over time come from bench/server_load.sh).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <vector>

#include "tests/server/server_fixture.hpp"

namespace hopper::test {
namespace {

using clock_type = std::chrono::steady_clock;

// The run's particle-steps per wall second over a window of `span`, from two live statuses.
double speed_over(httplib::Client& c, const std::string& id, std::chrono::milliseconds span) {
  const json a = run_status(c, id);
  std::this_thread::sleep_for(span);
  const json b = run_status(c, id);
  const double steps = static_cast<double>(b["step"].get<std::int64_t>() - a["step"].get<std::int64_t>());
  const double wall = b["wall_seconds"].get<double>() - a["wall_seconds"].get<double>();
  return wall > 0 ? steps * b["particles"].get<double>() / wall : 0.0;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())));
  return v[k];
}

TEST(Load, ThirtyTwoClientsPollingWhileARunAdvances) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, long_scene("load"));
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("step", 0) > 100; }));

  const double quiet = speed_over(*c, id, 1500ms);

  constexpr int kClients = 32;
  const auto duration = 3s;
  std::atomic<bool> go{false};
  std::vector<std::vector<double>> latencies(kClients);
  std::vector<int> failures(kClients, 0);
  std::vector<std::thread> clients;
  for (int k = 0; k < kClients; ++k) {
    clients.emplace_back([&, k] {
      httplib::Client cl("127.0.0.1", s.port());
      cl.set_connection_timeout(5);
      cl.set_read_timeout(10);
      while (!go.load()) std::this_thread::yield();
      const auto end = clock_type::now() + duration;
      while (clock_type::now() < end) {
        const auto t0 = clock_type::now();
        auto r = cl.Get("/api/runs/" + id);
        const double ms = std::chrono::duration<double, std::milli>(clock_type::now() - t0).count();
        if (!r || r->status != 200 || json::parse(r->body, nullptr, false).value("id", "") != id) {
          ++failures[k];
        } else {
          latencies[k].push_back(ms);
        }
        std::this_thread::sleep_for(5ms);  // a dashboard polls; it does not spin
      }
    });
  }
  go = true;
  std::this_thread::sleep_for(500ms);
  const double loaded = speed_over(*c, id, 2000ms);
  for (std::thread& t : clients) t.join();

  std::vector<double> all;
  int failed = 0;
  for (int k = 0; k < kClients; ++k) {
    all.insert(all.end(), latencies[k].begin(), latencies[k].end());
    failed += failures[k];
  }
  std::printf("[ measured ] %d clients, %zu requests in 3 s (%.0f/s), %d failed; latency p50 %.2f ms, "
              "p95 %.2f ms, p99 %.2f ms, max %.2f ms\n",
              kClients, all.size(), static_cast<double>(all.size()) / 3.0, failed,
              percentile(all, 0.50), percentile(all, 0.95), percentile(all, 0.99),
              percentile(all, 1.0));
  std::printf("[ measured ] run speed %.3g particle-steps/s quiet, %.3g under load (ratio %.2f)\n",
              quiet, loaded, quiet > 0 ? loaded / quiet : 0.0);
  EXPECT_EQ(failed, 0);
  EXPECT_GT(all.size(), static_cast<std::size_t>(kClients) * 10) << "far too few answers";
  EXPECT_GT(quiet, 0.0);
  EXPECT_GT(loaded, 0.0) << "the run stood still under load";
  EXPECT_EQ(c->Delete("/api/runs/" + id)->status, 204);
}

}  // namespace
}  // namespace hopper::test
