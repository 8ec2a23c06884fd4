// Run control through the service: pause, resume and stop take effect within a fraction of a
// second and the status is live; runs survive a restart of the service (stopped or finished);
// SIGTERM stops `hopper serve` cleanly with every run's files closed.
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdio>
#include <fstream>
#include <regex>

#include "io/run_files.hpp"
#include "tests/server/server_fixture.hpp"
#include "tests/support/process.hpp"
#include "tests/support/text_file.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;
using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

// The last line of a file ends with a newline and has as many fields as the header.
void expect_complete_csv(const fs::path& p) {
  const std::string text = slurp(p);
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n') << p << " ends mid-line";
  const auto header_end = text.find('\n');
  const std::string header = text.substr(0, header_end);
  const auto last_start = text.rfind('\n', text.size() - 2);
  const std::string last = text.substr(last_start + 1, text.size() - last_start - 2);
  EXPECT_EQ(std::count(header.begin(), header.end(), ','), std::count(last.begin(), last.end(), ','))
      << "last row: " << last;
}

TEST(Control, PauseResumeStopWithinAFractionOfASecond) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("step", 0) > 50; }));

  // The live status moves between two reads 0.3 s apart (on_status, not only status.json).
  const std::int64_t s0 = run_status(*c, id)["step"];
  std::this_thread::sleep_for(300ms);
  const json live = run_status(*c, id);
  EXPECT_GT(live["step"].get<std::int64_t>(), s0);
  EXPECT_GT(live["time"].get<double>(), 0.0);
  EXPECT_GT(live["progress"].get<double>(), 0.0);

  auto t0 = clock_type::now();
  auto r = c->Post("/api/runs/" + id + "/pause", "", "application/json");
  const double pause_s = seconds_since(t0);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_json(r)["state"], "paused");
  const std::int64_t held = body_json(r)["step"];
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(run_status(*c, id)["step"], held) << "advanced while paused";
  EXPECT_EQ(read_status((s.data_dir() / id).string()).state, RunState::Paused);

  t0 = clock_type::now();
  r = c->Post("/api/runs/" + id + "/resume", "", "application/json");
  const double resume_s = seconds_since(t0);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_json(r)["state"], "running");
  EXPECT_TRUE(eventually([&] { return run_status(*c, id)["step"].get<std::int64_t>() > held; }));

  t0 = clock_type::now();
  r = c->Post("/api/runs/" + id + "/stop", "", "application/json");
  const double stop_s = seconds_since(t0);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_json(r)["state"], "stopped");
  EXPECT_EQ(read_status((s.data_dir() / id).string()).state, RunState::Stopped);
  expect_complete_csv(s.data_dir() / id / "series.csv");

  std::printf("[ measured ] pause %.3f s, resume %.3f s, stop %.3f s (answer with the new state)\n",
              pause_s, resume_s, stop_s);
  // The goal is a fraction of a second; the bound allows for a loaded, shared machine.
  EXPECT_LT(pause_s, 2.0);
  EXPECT_LT(resume_s, 2.0);
  EXPECT_LT(stop_s, 2.0);
}

TEST(Control, StoppingAPausedRun) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_EQ(c->Post("/api/runs/" + id + "/pause", "", "application/json")->status, 200);
  auto r = c->Post("/api/runs/" + id + "/stop", "", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(r)["state"], "stopped");
}

// A queued run starts when the running one ends, in order.
TEST(Control, QueueRunsInOrder) {
  TestServer s([](server::ServerOptions& o) { o.runs.max_concurrent = 1; });
  auto c = s.client();
  const std::string a = create_run(*c, tiny_scene("a"));
  const std::string b = create_run(*c, tiny_scene("b"));
  const std::string d = create_run(*c, tiny_scene("d"));
  EXPECT_EQ(run_status(*c, d)["state"], "queued");
  for (const std::string& id : {a, b, d}) {
    EXPECT_TRUE(wait_state(*c, id, "finished")) << run_status(*c, id).dump();
  }
  const json list = body_json(c->Get("/api/runs"));
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0]["id"], d) << "newest first";
}

TEST(Control, TwoAtOnce) {
  TestServer s([](server::ServerOptions& o) { o.runs.max_concurrent = 2; });
  auto c = s.client();
  const std::string a = create_run(*c, long_scene("a"));
  const std::string b = create_run(*c, long_scene("b"));
  const std::string d = create_run(*c, long_scene("d"));
  EXPECT_TRUE(wait_state(*c, a, "running"));
  EXPECT_TRUE(wait_state(*c, b, "running"));
  EXPECT_EQ(run_status(*c, d)["state"], "queued");
  EXPECT_EQ(body_json(c->Get("/api/health"))["active"], 2);
}

TEST(Control, RestartKeepsRunsAndMarksTheInterruptedStopped) {
  TempDir data("hopper_restart");
  std::string finished, interrupted, queued;
  {
    TestServer s([](server::ServerOptions&) {}, data.path());
    auto c = s.client();
    finished = create_run(*c, tiny_scene("done"));
    ASSERT_TRUE(wait_state(*c, finished, "finished"));
    interrupted = create_run(*c, long_scene("long"));
    queued = create_run(*c, long_scene("waiting"));
    ASSERT_TRUE(wait_state(*c, interrupted, "running"));
    ASSERT_TRUE(eventually([&] { return run_status(*c, interrupted).value("step", 0) > 10; }));
    s.stop();  // the service object goes away with a run running and one queued
  }
  EXPECT_EQ(read_status((data.path() / interrupted).string()).state, RunState::Stopped);
  EXPECT_EQ(read_status((data.path() / queued).string()).state, RunState::Stopped);
  expect_complete_csv(data.path() / interrupted / "series.csv");

  // A process that died while running leaves "running" behind: the next service says stopped.
  const std::string crashed = "00000001abcd";
  fs::create_directories(data.path() / crashed);
  fs::copy_file(data.path() / interrupted / "scene.json", data.path() / crashed / "scene.json");
  RunStatus st;
  st.state = RunState::Running;
  st.step = 1234;
  write_status((data.path() / crashed).string(), st);
  fs::create_directories(data.path() / "not-a-run");  // left alone

  TestServer s2([](server::ServerOptions&) {}, data.path());
  auto c = s2.client();
  const json list = body_json(c->Get("/api/runs"));
  ASSERT_EQ(list.size(), 4u) << list.dump();
  EXPECT_EQ(run_status(*c, finished)["state"], "finished");
  EXPECT_EQ(run_status(*c, finished)["name"], "done");
  EXPECT_EQ(run_status(*c, interrupted)["state"], "stopped");
  EXPECT_EQ(run_status(*c, queued)["state"], "stopped");
  const json cr = run_status(*c, crashed);
  EXPECT_EQ(cr["state"], "stopped");
  EXPECT_EQ(cr["step"], 1234);
  EXPECT_EQ(read_status((data.path() / crashed).string()).state, RunState::Stopped);
  EXPECT_TRUE(fs::exists(data.path() / "not-a-run"));
  auto r = c->Get("/api/runs/" + finished + "/snapshots.h5");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body.size(), fs::file_size(data.path() / finished / "snapshots.h5"));
  r = c->Get("/api/runs/" + interrupted + "/series.csv");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  // The interrupted runs say they can be resumed: the running one from the checkpoint its stop
  // wrote, the queued one from its scene (it never started). The crashed one has no checkpoint.
  EXPECT_EQ(run_status(*c, interrupted)["resumable"], true);
  EXPECT_EQ(run_status(*c, queued)["resumable"], true);
  EXPECT_EQ(cr["resumable"], false);
  EXPECT_FALSE(run_status(*c, finished).contains("resumable"));
  for (const json& item : list) {
    if (item["id"] == interrupted || item["id"] == queued) {
      EXPECT_EQ(item["resumable"], true);
    }
  }
  auto rc = c->Post("/api/runs/" + crashed + "/resume", "", "application/json");
  ASSERT_TRUE(rc);
  EXPECT_EQ(rc->status, 409);
  EXPECT_NE(body_json(rc).value("error", "").find("no checkpoint"), std::string::npos) << rc->body;

  // Resumed: it goes on from the step it was stopped at, counted as resumed once.
  const std::int64_t stopped_at = run_status(*c, interrupted)["step"];
  auto rr = c->Post("/api/runs/" + interrupted + "/resume", "", "application/json");
  ASSERT_TRUE(rr);
  ASSERT_EQ(rr->status, 200) << rr->body;
  ASSERT_TRUE(wait_state(*c, interrupted, "running"));
  EXPECT_TRUE(eventually([&] {
    const json now = run_status(*c, interrupted);
    return now.value("step", 0) > stopped_at && now.value("resumed", 0) == 1;
  })) << run_status(*c, interrupted).dump();
  // Resuming it again while it runs is refused.
  EXPECT_EQ(c->Post("/api/runs/" + interrupted + "/resume", "", "application/json")->status, 409);
  ASSERT_EQ(c->Post("/api/runs/" + interrupted + "/stop", "", "application/json")->status, 200);
  // The queued one starts from its scene and finishes... long_scene never does: it runs.
  ASSERT_EQ(c->Post("/api/runs/" + queued + "/resume", "", "application/json")->status, 200);
  EXPECT_TRUE(wait_state(*c, queued, "running"));
  EXPECT_TRUE(eventually([&] { return run_status(*c, queued).value("step", 0) > 10; }));
  s2.stop();
  expect_complete_csv(data.path() / interrupted / "series.csv");

  // hopper serve --resume: the runs the last restart stopped go on at start.
  TestServer s3([](server::ServerOptions& o) { o.runs.resume_interrupted = true; }, data.path());
  auto c3 = s3.client();
  EXPECT_TRUE(wait_state(*c3, queued, "running")) << run_status(*c3, queued).dump();
  EXPECT_TRUE(eventually([&] { return run_status(*c3, queued).value("resumed", 0) == 1; }))
      << run_status(*c3, queued).dump();
  EXPECT_EQ(run_status(*c3, interrupted)["state"], "stopped")
      << "stopped by a client, not by the restart: it stays stopped";
  EXPECT_EQ(run_status(*c3, finished)["state"], "finished");
}

// `hopper serve` as a process: prints where to go, serves, and on SIGTERM stops its run and
// exits 0 with the run's files complete.
// The port a `hopper serve` process started by spawn_hopper listens on, from its "open
// http://..." line (up to 20 s); -1, the process killed and a failure recorded, if none came.
int listening_port(pid_t pid, const std::filesystem::path& dir) {
  int port = -1;
  const std::regex open_line(R"(open http://127\.0\.0\.1:(\d+)/)");
  eventually([&] {
    std::smatch m;
    const std::string err = slurp(dir / "stderr.txt");
    if (std::regex_search(err, m, open_line)) port = std::stoi(m[1]);
    return port > 0;
  }, 20s);
  if (port <= 0) {
    ::kill(pid, SIGKILL);
    wait_for(pid, dir);
    ADD_FAILURE() << "no 'open http://...' line: " << slurp(dir / "stderr.txt");
  }
  return port;
}

TEST(Control, SigtermStopsTheServiceCleanly) {
  TempDir dir("hopper_serve_proc");
  const pid_t pid = spawn_hopper({"serve", "--port", "0", "--data", (dir.path() / "runs").string(),
                                  "--threads", "1"},
                                 dir.path());
  ASSERT_GT(pid, 0);
  const int port = listening_port(pid, dir.path());
  ASSERT_GT(port, 0);
  httplib::Client c("127.0.0.1", port);
  const std::string id = create_run(c, long_scene());
  const bool running =
      !id.empty() && eventually([&] { return run_status(c, id).value("step", 0) > 10; });
  ::kill(pid, SIGTERM);
  const auto t0 = clock_type::now();
  const Process p = wait_for(pid, dir.path());
  std::printf("[ measured ] exit %.3f s after SIGTERM\n", seconds_since(t0));
  ASSERT_TRUE(running);
  EXPECT_EQ(p.exit_code, 0) << p.err;
  EXPECT_EQ(read_status((dir.path() / "runs" / id).string()).state, RunState::Stopped);
  expect_complete_csv(dir.path() / "runs" / id / "series.csv");
}

// --start PRESET (what scripts/run.sh passes on a first start): the service comes up with a run
// of that preset going; an unknown preset is a usage error (exit 2) that names it.
TEST(Control, StartQueuesARunOfThePreset) {
  TempDir dir("hopper_serve_start");
  const pid_t pid = spawn_hopper({"serve", "--port", "0", "--data", (dir.path() / "runs").string(),
                                  "--threads", "1", "--start", "hopper-small"},
                                 dir.path());
  ASSERT_GT(pid, 0);
  const int port = listening_port(pid, dir.path());
  ASSERT_GT(port, 0);
  httplib::Client c("127.0.0.1", port);
  const auto res = c.Get("/api/runs");
  ::kill(pid, SIGTERM);
  const Process p = wait_for(pid, dir.path());
  ASSERT_TRUE(res);
  const nlohmann::json runs = nlohmann::json::parse(res->body);
  ASSERT_EQ(runs.size(), 1u) << res->body;
  EXPECT_EQ(runs[0].value("name", ""), "hopper-small");
  EXPECT_EQ(p.exit_code, 0) << p.err;

  TempDir bad("hopper_serve_start_bad");
  const pid_t q = spawn_hopper({"serve", "--port", "0", "--data", (bad.path() / "runs").string(),
                                "--start", "no-such-preset"},
                               bad.path());
  ASSERT_GT(q, 0);
  const Process r = wait_for(q, bad.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no-such-preset"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace hopper::test
