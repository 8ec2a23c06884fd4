// hopper_server_load: the service under a polling load, for bench/server_load.sh. Starts the
// service in-process on a free loopback port with a fresh data directory, starts one long run
// from the hopper-small preset, measures the run's speed (particle-steps per wall second, from
// two live statuses) with no client, then with N clients each polling GET /api/runs/{id} every
// `--interval` ms, and prints one JSON line: requests, failures, latency percentiles [ms], the
// two speeds and their ratio.
//
//   hopper_server_load [--clients 32] [--seconds 5] [--particles 2500] [--threads 1]
//                      [--interval 5]
#include "server/http_server.hpp"
// clang-format off
#include <httplib.h>  // after Eigen (through io/): <resolv.h> defines _res
// clang-format on

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#ifndef HOPPER_SCENES_DIR
#define HOPPER_SCENES_DIR "scenes"
#endif

namespace {

using json = nlohmann::json;
using clock_type = std::chrono::steady_clock;

json get_status(httplib::Client& c, const std::string& id) {
  auto r = c.Get("/api/runs/" + id);
  if (!r || r->status != 200) throw std::runtime_error("GET /api/runs/" + id + " failed");
  return json::parse(r->body);
}

double speed_over(httplib::Client& c, const std::string& id, double seconds) {
  const json a = get_status(c, id);
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const json b = get_status(c, id);
  const double steps = static_cast<double>(b["step"].get<long long>() - a["step"].get<long long>());
  const double wall = b["wall_seconds"].get<double>() - a["wall_seconds"].get<double>();
  return wall > 0 ? steps * b["particles"].get<double>() / wall : 0.0;
}

double percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

long long flag(int argc, char** argv, const std::string& name, long long def) {
  for (int k = 1; k + 1 < argc; ++k) {
    if (argv[k] == "--" + name) return std::atoll(argv[k + 1]);
  }
  return def;
}

}  // namespace

int main(int argc, char** argv) {
  const int clients = static_cast<int>(flag(argc, argv, "clients", 32));
  const double seconds = static_cast<double>(flag(argc, argv, "seconds", 5));
  const long long particles = flag(argc, argv, "particles", 2500);
  const int threads = static_cast<int>(flag(argc, argv, "threads", 1));
  const int interval_ms = static_cast<int>(flag(argc, argv, "interval", 5));

  const std::filesystem::path data =
      std::filesystem::temp_directory_path() / ("hopper_server_load_" + std::to_string(::getpid()));
  std::filesystem::remove_all(data);
  int rc = 0;
  try {
    hopper::server::ServerOptions opt;
    opt.port = 0;
    opt.runs.data_dir = data.string();
    opt.runs.scenes_dir = HOPPER_SCENES_DIR;
    opt.runs.threads = threads;
    hopper::server::HttpServer server(opt);
    const int port = server.start();
    httplib::Client c("127.0.0.1", port);
    // The preset, held in its settle stage long enough for both measurements.
    const json body = {{"preset", "hopper-small"},
                       {"set",
                        {{"particles.fill.count", particles},
                         {"stages.1.until", nullptr},
                         {"stages.1.max_duration", nullptr},
                         {"stages.1.duration", 1.0e5}}}};
    auto r = c.Post("/api/runs", body.dump(), "application/json");
    if (!r || r->status != 201) throw std::runtime_error("POST /api/runs: " + (r ? r->body : ""));
    const std::string id = json::parse(r->body)["id"];
    // Past the fill stage's insertion and into steady stepping.
    while (get_status(c, id)["stage"] != "settle") {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const double quiet = speed_over(c, id, seconds);

    std::atomic<bool> go{false};
    std::vector<std::vector<double>> lat(static_cast<std::size_t>(clients));
    std::vector<long long> failures(static_cast<std::size_t>(clients), 0);
    std::vector<std::thread> pool;
    const auto span = std::chrono::duration<double>(seconds + 1.0);
    for (int k = 0; k < clients; ++k) {
      pool.emplace_back([&, k] {
        httplib::Client cl("127.0.0.1", port);
        cl.set_read_timeout(10);
        while (!go.load()) std::this_thread::yield();
        const auto end = clock_type::now() + span;
        while (clock_type::now() < end) {
          const auto t0 = clock_type::now();
          auto res = cl.Get("/api/runs/" + id);
          const double ms =
              std::chrono::duration<double, std::milli>(clock_type::now() - t0).count();
          if (res && res->status == 200) {
            lat[static_cast<std::size_t>(k)].push_back(ms);
          } else {
            ++failures[static_cast<std::size_t>(k)];
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(interval_ms));
        }
      });
    }
    go = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const double loaded = speed_over(c, id, seconds);
    for (std::thread& t : pool) t.join();
    std::vector<double> all;
    long long failed = 0;
    for (int k = 0; k < clients; ++k) {
      all.insert(all.end(), lat[static_cast<std::size_t>(k)].begin(), lat[static_cast<std::size_t>(k)].end());
      failed += failures[static_cast<std::size_t>(k)];
    }
    const double requests = static_cast<double>(all.size() + static_cast<std::size_t>(failed));
    json out = {{"clients", clients},
                {"interval_ms", interval_ms},
                {"particles", particles},
                {"threads", threads},
                {"seconds", seconds},
                {"requests", requests},
                {"requests_per_s", requests / span.count()},
                {"failures", failed},
                {"latency_ms",
                 {{"p50", percentile(all, 0.50)},
                  {"p95", percentile(all, 0.95)},
                  {"p99", percentile(all, 0.99)},
                  {"max", percentile(all, 1.0)}}},
                {"particle_steps_per_s_quiet", quiet},
                {"particle_steps_per_s_loaded", loaded},
                {"speed_ratio", quiet > 0 ? loaded / quiet : 0.0}};
    std::cout << out.dump() << std::endl;
    server.stop();
    rc = failed == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "hopper_server_load: " << e.what() << "\n";
    rc = 1;
  }
  std::error_code ec;
  std::filesystem::remove_all(data, ec);
  return rc;
}
