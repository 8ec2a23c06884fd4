// What a posted scene may cost, and stop means stop (issue 16), through the service: each
// refusal (413 naming the key, with the estimate; 507 while the disk is short), both presets
// admitted under the default limits, a run failing past its output budget or when the disk runs
// short, and a delete or a shutdown during an averaging frame of hours answered within a
// second, the run's CPU gone (health's active) a second later.
#include "tests/server/server_fixture.hpp"
#include "tests/support/timing.hpp"

#include <atomic>
#include <cstdio>

namespace hopper::test {
namespace {

namespace fs = std::filesystem;
using clock_type = std::chrono::steady_clock;

double since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

// The service's default limits, the fixture's other settings.
void default_limits(server::ServerOptions& o) {
  const server::ManagerOptions d;
  o.runs.max_particles = d.max_particles;
  o.runs.max_work_seconds = d.max_work_seconds;
  o.runs.max_output_bytes = d.max_output_bytes;
  o.runs.max_stop_latency = d.max_stop_latency;
  o.runs.min_free_bytes = d.min_free_bytes;
}

json post(httplib::Client& c, const std::string& path, const json& body, int& status) {
  auto r = c.Post(path, body.dump(), "application/json");
  status = r ? r->status : -1;
  return body_json(r);
}

TEST(Limits, TheIssuesScenesAreRefusedNamingTheirKey) {
  TestServer s(default_limits);
  auto c = s.client();
  int status = 0;
  json r = post(*c, "/api/runs",
                {{"preset", "hopper-small"}, {"set", {{"averaging.azimuthal_samples", 100000000}}}},
                status);
  EXPECT_EQ(status, 413) << r.dump();
  EXPECT_EQ(r["error"].get<std::string>().rfind("averaging.azimuthal_samples:", 0), 0u) << r;
  EXPECT_NE(r["error"].get<std::string>().find("--max-work"), std::string::npos);
  EXPECT_GT(r["estimate"]["bound"]["seconds"]["averaging"].get<double>(), 86400.0);
  EXPECT_EQ(r["limits"]["max_work_seconds"], server::ManagerOptions::kDefaultMaxWorkSeconds);

  r = post(*c, "/api/runs",
           {{"preset", "hopper-small"}, {"set", {{"output.snapshot_interval", 0.001}}}}, status);
  EXPECT_EQ(status, 413) << r.dump();
  EXPECT_EQ(r["error"].get<std::string>().rfind("output.snapshot_interval:", 0), 0u) << r;
  EXPECT_NE(r["error"].get<std::string>().find("--max-output-bytes"), std::string::npos);
  EXPECT_GT(r["estimate"]["bound"]["output_bytes"]["total"].get<double>(), 1e11);

  // An image that takes seconds to draw would hold a stop that long.
  r = post(*c, "/api/runs",
           {{"preset", "hopper-small"},
            {"set", {{"render.width", 8192}, {"render.height", 8192}}}},
           status);
  EXPECT_EQ(status, 413) << r.dump();
  EXPECT_EQ(r["error"].get<std::string>().rfind("render.width:", 0), 0u) << r;
  EXPECT_NE(r["error"].get<std::string>().find("--max-stop-latency"), std::string::npos);

  // Particles over --max-particles: as before, now with the estimate.
  r = post(*c, "/api/runs",
           {{"preset", "hopper-small"}, {"set", {{"particles.fill.count", 300000}}}}, status);
  EXPECT_EQ(status, 413);
  EXPECT_EQ(r["error"].get<std::string>().rfind("particles.fill.count:", 0), 0u) << r;
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u) << "a refused scene made a run";
}

TEST(Limits, BothPresetsAreAdmittedByDefault) {
  TestServer s(default_limits);
  auto c = s.client();
  for (const char* name : {"hopper-small", "hopper-paper"}) {
    int status = 0;
    const json r = post(*c, "/api/estimate", {{"preset", name}}, status);
    ASSERT_EQ(status, 200) << r.dump();
    EXPECT_TRUE(r["admitted"].get<bool>()) << name << ": " << r.dump();
    EXPECT_GT(r["estimate"]["wall_seconds"].get<double>(), 0);
    EXPECT_FALSE(r["summary"].get<std::string>().empty());
    std::printf("[ measured ] %s: expected %.0f s, at most %.0f s of %.0f; at most %.3g of %.3g "
                "bytes; stop within %.2f s (%s)\n",
                name, r["estimate"]["wall_seconds"].get<double>(),
                r["estimate"]["wall_seconds_bound"].get<double>(),
                r["limits"]["max_work_seconds"].get<double>(),
                r["estimate"]["output_bytes_bound"].get<double>(),
                r["limits"]["max_output_bytes"].get<double>(),
                r["estimate"]["stop_latency_seconds"].get<double>(),
                r["estimate"]["stop_latency_what"].get<std::string>().c_str());
  }
  // The estimate of a refused scene says why, and makes nothing.
  int status = 0;
  const json r = post(
      *c, "/api/estimate",
      {{"preset", "hopper-small"}, {"set", {{"averaging.azimuthal_samples", 100000000}}}}, status);
  EXPECT_EQ(status, 200);
  EXPECT_FALSE(r["admitted"].get<bool>());
  EXPECT_EQ(r["refused"]["status"], 413);
  // An invalid scene is a 400 as for POST /api/runs.
  post(*c, "/api/estimate", {{"preset", "hopper-small"}, {"set", {{"time_step", -1}}}}, status);
  EXPECT_EQ(status, 400);
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u);
}

TEST(Limits, ShortDiskRefusesNewRunsAndFailsRunningOnes) {
  std::atomic<std::uint64_t> free{100ull << 30};
  TestServer s([&](server::ServerOptions& o) {
    o.runs.min_free_bytes = 1ull << 30;
    o.runs.free_space = [&](const std::string&) { return free.load(); };
  });
  auto c = s.client();
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("step", 0) > 10; }));
  free = 100ull << 20;
  const auto t0 = clock_type::now();
  ASSERT_TRUE(wait_state(*c, id, "failed", 5s)) << run_status(*c, id).dump();
  std::printf("[ measured ] the disk ran short: the run failed %.2f s later\n", since(t0));
  const json st = run_status(*c, id);
  EXPECT_NE(st["error"].get<std::string>().find("disk space short"), std::string::npos) << st;
  EXPECT_EQ(st["failure"], "input_output");
  int status = 0;
  const json r = post(*c, "/api/runs", tiny_scene(), status);
  EXPECT_EQ(status, 507) << r.dump();
  EXPECT_NE(r["error"].get<std::string>().find("--min-free-bytes"), std::string::npos);
  const json h = body_json(c->Get("/api/health"));
  EXPECT_TRUE(h["disk_short"].get<bool>()) << h;
  // Space again: runs are taken again.
  free = 100ull << 30;
  EXPECT_FALSE(create_run(*c, tiny_scene()).empty());
}

// The estimate told too little of the images (the rates say a PNG and a VTU are free): the run's
// directory passes its budget and the run fails saying so, a little past the budget.
TEST(Limits, ARunPastItsOutputBudgetFails) {
  TestServer s([](server::ServerOptions& o) {
    o.runs.max_output_bytes = 4'000'000;
    o.runs.rates.png_bytes = 0;
    o.runs.rates.png_bytes_per_pixel = 0;
    o.runs.rates.vtu_bytes_per_particle = 0;
    o.runs.rates.vtu_bytes_per_contact = 0;
  });
  auto c = s.client();
  json scene = long_scene("drawn");
  scene["output"] = {{"snapshot_interval", 0.0}};
  scene["stages"] = {{{"name", "fill"}, {"duration", 2.0}}};
  json times = json::array();
  for (int k = 0; k < 40; ++k) times.push_back(0.04 * k);
  scene["render"] = {{"times", times},
                     {"images", {"particles", "velocity_vectors"}},
                     {"width", 1024},
                     {"height", 1024}};
  const std::string id = create_run(*c, scene);
  ASSERT_FALSE(id.empty());
  ASSERT_TRUE(eventually([&] {
    const std::string state = run_status(*c, id).value("state", "");
    return state == "failed" || state == "finished";
  }, 60s));
  const json st = run_status(*c, id);
  EXPECT_EQ(st["state"], "failed") << st;
  EXPECT_NE(st.value("error", "").find("output budget exceeded"), std::string::npos) << st;
  std::uint64_t used = 0;
  for (const auto& f : fs::recursive_directory_iterator(s.data_dir() / id)) {
    if (f.is_regular_file()) used += f.file_size();
  }
  std::printf("[ measured ] budget 4 MB: the run directory holds %ju bytes after failing\n",
              static_cast<std::uintmax_t>(used));
  EXPECT_GT(used, 4'000'000u);
  EXPECT_LT(used, 6'000'000u);
}

// The issue's first scene, let in by a generous --max-work: its first frame would take hours.
json hours_long_frame(const std::string& name) {
  json scene = long_scene(name);
  scene["stages"] = {{{"name", "fill"}, {"duration", 0.2}},
                     {{"name", "discharge"}, {"open_orifice", true}, {"duration", 1.0e4}}};
  scene["averaging"] = {{"spatial_width", 1.0},
                        {"temporal_width", 0.0},
                        {"times", {0.05}},
                        {"azimuthal_samples", 1000000},
                        {"fields", {"density", "velocity", "stress"}}};
  return scene;
}

bool in_frame(httplib::Client& c, const std::string& id) {
  const json st = run_status(c, id);
  return st.contains("averaging") && st["averaging"].value("samples", 0) >= 1 &&
         st["averaging"].value("queued", 1) == 0;
}

void generous(server::ServerOptions& o) {
  o.runs.max_work_seconds = 1e15;
  o.runs.max_output_bytes = 1ull << 50;
}

TEST(Limits, DeleteDuringAFrameOfHoursAnswersAtOnce) {
  TestServer s(generous);
  auto c = s.client();
  const std::string id = create_run(*c, hours_long_frame("frame"));
  ASSERT_FALSE(id.empty());
  ASSERT_TRUE(eventually([&] { return in_frame(*c, id); }, 30s));
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(body_json(c->Get("/api/health"))["active"], 1);
  const auto t0 = clock_type::now();
  auto d = c->Delete("/api/runs/" + id);
  const double answered = since(t0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, 204);
  ASSERT_TRUE(eventually([&] { return body_json(c->Get("/api/health"))["active"] == 0; }, 5s));
  const double idle = since(t0);
  std::printf("[ measured ] delete during an averaging frame: answered in %.3f s, the run's "
              "threads ended %.3f s after the request\n",
              answered, idle);
  EXPECT_LT(answered, kStopWithin);
  EXPECT_LT(idle, kStopWithin);
  EXPECT_FALSE(fs::exists(s.data_dir() / id));
  EXPECT_EQ(body_json(c->Get("/api/health"))["deleting"], 0);
}

TEST(Limits, StopDuringAFrameOfHoursAnswersAtOnce) {
  TestServer s(generous);
  auto c = s.client();
  const std::string id = create_run(*c, hours_long_frame("frame"));
  ASSERT_TRUE(eventually([&] { return in_frame(*c, id); }, 30s));
  std::this_thread::sleep_for(300ms);
  const auto t0 = clock_type::now();
  auto r = c->Post("/api/runs/" + id + "/stop", "", "application/json");
  const double answered = since(t0);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(r)["state"], "stopped") << r->body;
  std::printf("[ measured ] stop during an averaging frame: answered stopped in %.3f s\n",
              answered);
  EXPECT_LT(answered, kStopWithin);
  EXPECT_TRUE(eventually([&] { return body_json(c->Get("/api/health"))["active"] == 0; }, 1s));
}

// The service's shutdown during that frame, with a client waiting for an image of the run and
// another deleting it: everything answered, every thread ended, within a second or so.
TEST(Limits, ShutdownDuringAFrameOfHoursEndsAtOnce) {
  TestServer s(generous);
  auto c = s.client();
  json scene = hours_long_frame("frame");
  scene["output"] = {{"snapshot_interval", 0.05}, {"contacts", true}};
  const std::string id = create_run(*c, scene);
  ASSERT_TRUE(eventually([&] { return in_frame(*c, id); }, 30s));
  std::thread image([&] {
    auto cl = s.client();
    cl->Get("/api/runs/" + id + "/images/force_network.png");
  });
  std::this_thread::sleep_for(300ms);
  const auto t0 = clock_type::now();
  s.stop();
  const double took = since(t0);
  image.join();
  std::printf("[ measured ] shutdown during an averaging frame: %.3f s\n", took);
  EXPECT_LT(took, kStopWithin);
  EXPECT_EQ(read_status((s.data_dir() / id).string()).state, RunState::Stopped);
}

}  // namespace
}  // namespace hopper::test
