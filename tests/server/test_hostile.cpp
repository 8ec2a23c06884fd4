// A hostile client (issue 16): with the service's default limits it finds, through POST
// /api/estimate, the most expensive scene of each kind that the limits still admit (the most
// azimuths, particles, snapshots, pixels), posts them (one runs at a time, the service's
// default), asks for their images while they work and deletes them mid-work. Meanwhile a poller asks /api/health every 20 ms:
// its p99 stays under 100 ms, and every deleted run's threads end within a second of its
// DELETE (health's "active" and "deleting").
#include "tests/server/server_fixture.hpp"
#include "tests/support/timing.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <vector>

namespace hopper::test {
namespace {

using clock_type = std::chrono::steady_clock;

double since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

// hopper-small started at once: a short fill, the orifice open, frames and images early.
json base_set() {
  return {{"stages", json::array({{{"name", "fill"}, {"duration", 0.3}},
                                  {{"name", "discharge"}, {"open_orifice", true},
                                   {"duration", 300.0}}})},
          {"averaging.times", {0.2}},
          {"averaging.temporal_width", 0.0},
          {"render.times", {0.1, 0.2, 0.3, 0.4, 0.5}}};
}

bool admitted(httplib::Client& c, const json& set) {
  auto r = c.Post("/api/estimate", json({{"preset", "hopper-small"}, {"set", set}}).dump(),
                  "application/json");
  return r && r->status == 200 && body_json(r).value("admitted", false);
}

// The largest (or, with smaller_is_costlier, the smallest) value of `key` in [lo, hi] that the
// limits admit, by bisection on a log scale.
double costliest(httplib::Client& c, json set, const std::string& key, double lo, double hi,
                 bool integer, bool smaller_is_costlier = false) {
  const auto ok = [&](double v) {
    set[key] = integer ? json(static_cast<long long>(v)) : json(v);
    return admitted(c, set);
  };
  double good = smaller_is_costlier ? hi : lo, bad = smaller_is_costlier ? lo : hi;
  if (!ok(good)) return NAN;
  for (int k = 0; k < 30; ++k) {
    const double mid = std::sqrt(good * bad);
    if (integer && std::abs(std::round(mid) - std::round(good)) < 1) break;
    (ok(mid) ? good : bad) = mid;
  }
  return integer ? std::floor(good) : good;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

TEST(Hostile, CostliestScenesDeletedMidWork) {
  TestServer s([](server::ServerOptions& o) {
    const server::ManagerOptions d;
    o.runs.max_particles = d.max_particles;
    o.runs.max_work_seconds = d.max_work_seconds;
    o.runs.max_output_bytes = d.max_output_bytes;
    o.runs.max_stop_latency = d.max_stop_latency;
    o.runs.max_concurrent = d.max_concurrent;  // one at a time, as hopper serve by default
    o.runs.threads = 2;
  });
  auto c = s.client();

  // The costliest scene of each kind the default limits admit.
  std::vector<std::pair<std::string, json>> scenes;
  {
    json a = base_set();
    const double azimuths = costliest(*c, base_set(), "averaging.azimuthal_samples", 16, 1e9, true);
    ASSERT_FALSE(std::isnan(azimuths)) << "not even 16 azimuths are admitted";
    a["averaging.azimuthal_samples"] = static_cast<long long>(azimuths);
    scenes.push_back({"azimuths", a});
    json p = base_set();
    p["hopper.diameter"] = 20.0;
    p["hopper.height"] = 120.0;
    p["particles.fill.count"] = 20000;  // what fits the fill region; then the work limit
    p["stages.1.duration"] = costliest(*c, p, "stages.1.duration", 1, 1e5, false);
    scenes.push_back({"particles", p});
    json o = base_set();
    o["output.snapshot_interval"] =
        costliest(*c, base_set(), "output.snapshot_interval", 0.001, 5.0, false, true);
    scenes.push_back({"snapshots", o});
    json r = base_set();
    const double px = costliest(*c, base_set(), "render.width", 16, 8192, true);
    ASSERT_FALSE(std::isnan(px)) << "not even 16 pixels wide are admitted";
    r["render.width"] = static_cast<long long>(px);
    r["render.height"] = static_cast<long long>(px);
    while (!admitted(*c, r) && r["render.height"].get<long long>() > 16) {
      r["render.height"] = r["render.height"].get<long long>() * 9 / 10;
    }
    scenes.push_back({"pixels", r});
  }
  for (const auto& [what, set] : scenes) {
    std::printf("[ measured ] costliest %s: %s\n", what.c_str(), set.dump().c_str());
    ASSERT_TRUE(admitted(*c, set)) << what << ": " << set.dump();
  }

  // The health poller.
  std::atomic<bool> done{false};
  std::vector<double> health_ms;
  std::mutex hm;
  int health_failures = 0;
  std::thread poller([&] {
    auto cl = s.client();
    while (!done) {
      const auto t0 = clock_type::now();
      auto r = cl->Get("/api/health");
      const double ms = since(t0) * 1000;
      {
        std::lock_guard<std::mutex> lock(hm);
        if (!r || r->status != 200) ++health_failures;
        health_ms.push_back(ms);
      }
      std::this_thread::sleep_for(20ms);
    }
  });

  std::vector<double> ends;
  for (std::size_t k = 0; k < scenes.size(); ++k) {
    std::vector<std::string> ids;
    for (std::size_t j = k; j < std::min(k + 1, scenes.size()); ++j) {
      const std::string id =
          create_run(*c, {{"preset", "hopper-small"}, {"set", scenes[j].second}});
      ASSERT_FALSE(id.empty()) << scenes[j].first;
      ids.push_back(id);
    }
    for (const std::string& id : ids) ASSERT_TRUE(wait_state(*c, id, "running", 20s));
    // At work: past the fill, into the discharge (frames, images, snapshots).
    for (const std::string& id : ids) {
      eventually([&] { return run_status(*c, id).value("discharge_time", 0.0) > 0.25; }, 15s);
    }
    // Image requests while they work, and the deletes in the middle of them.
    std::vector<std::thread> askers;
    for (const std::string& id : ids) {
      for (const char* kind : {"particles", "force_network", "density", "stress_zz"}) {
        askers.emplace_back([&s, id, kind] {
          auto cl = s.client();
          for (int i = 0; i < 2; ++i) cl->Get("/api/runs/" + id + "/images/" + kind + ".png");
        });
      }
    }
    std::this_thread::sleep_for(300ms);
    // Deleted, timed until its directory is gone (the last thing its thread does before it
    // ends).
    std::vector<std::thread> deleters;
    std::vector<double> took(ids.size(), -1);
    for (std::size_t j = 0; j < ids.size(); ++j) {
      deleters.emplace_back([&, j] {
        auto cl = s.client();
        const auto t0 = clock_type::now();
        auto d = cl->Delete("/api/runs/" + ids[j]);
        if (!d || d->status != 204) return;
        if (eventually([&] { return !std::filesystem::exists(s.data_dir() / ids[j]); }, 5s)) {
          took[j] = since(t0);
        }
      });
    }
    for (std::thread& t : deleters) t.join();
    for (std::size_t j = 0; j < ids.size(); ++j) {
      std::printf("[ measured ] %s deleted mid-work: its threads ended %.3f s after the DELETE\n",
                  scenes[k + j].first.c_str(), took[j]);
      EXPECT_GE(took[j], 0) << scenes[k + j].first << ": not deleted";
      ends.push_back(took[j]);
    }
    EXPECT_TRUE(eventually([&] {
      const json h = body_json(c->Get("/api/health"));
      return h["active"] == 0 && h["deleting"] == 0;
    }, 2s));
    for (std::thread& t : askers) t.join();
  }
  done = true;
  poller.join();
  std::lock_guard<std::mutex> lock(hm);
  std::printf("[ measured ] /api/health: %zu requests, p50 %.1f ms, p99 %.1f ms, max %.1f ms\n",
              health_ms.size(), percentile(health_ms, 0.5), percentile(health_ms, 0.99),
              percentile(health_ms, 1.0));
  EXPECT_EQ(health_failures, 0);
  EXPECT_LT(percentile(health_ms, 0.99), 100.0 * kTimeScale);
  for (double e : ends) EXPECT_LT(e, kStopWithin);
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u);
}

}  // namespace
}  // namespace hopper::test
