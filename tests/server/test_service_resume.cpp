// A stopped run resumed through the service (POST /api/runs/{id}/resume) is, to the bit, the run
// never interrupted: the same resume as `hopper resume` (run/run.hpp resume_run). And deleting a
// run never leaves half of one: its directory is renamed out of the list first, and a delete a
// killed service did not finish is finished by the next.
#include <gtest/gtest.h>

#include <fstream>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "run/run.hpp"
#include "tests/server/server_fixture.hpp"
#include "tests/support/resume.hpp"
#include "tests/support/run_compare.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

TEST(ServiceResume, StoppedAndResumedThroughTheServiceIsTheRunNeverInterrupted) {
  TempDir dir("hopper_service_resume");
  const std::string scene_path = (dir.path() / "scene.json").string();
  write_json_file(scene_path, resume_scene());
  RunOptions o;
  o.out_dir = (dir.path() / "reference").string();
  o.threads = 1;
  const RunStatus ref = run_scene(load_scene_file(scene_path, {}), o);
  ASSERT_EQ(ref.state, RunState::Finished) << ref.error;

  TestServer s([](server::ServerOptions& opt) { opt.runs.threads = 2; });
  auto c = s.client();
  const std::string id = create_run(*c, resume_scene());
  ASSERT_FALSE(id.empty());
  // Stopped in the discharge, after a checkpoint or two.
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("discharge_time", 0.0) > 1.0; },
                         120s))
      << run_status(*c, id).dump();
  auto r = c->Post("/api/runs/" + id + "/stop", "", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  ASSERT_EQ(body_json(r)["state"], "stopped") << r->body;
  const json stopped = run_status(*c, id);
  EXPECT_EQ(stopped["resumable"], true) << stopped.dump();
  ASSERT_LT(stopped["step"].get<std::int64_t>(), ref.step) << "it should stop before the end";

  r = c->Post("/api/runs/" + id + "/resume", "", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  ASSERT_TRUE(wait_state(*c, id, "finished", 180s)) << run_status(*c, id).dump();
  const json done = run_status(*c, id);
  EXPECT_EQ(done["resumed"], 1);
  EXPECT_EQ(done["step"], ref.step);
  EXPECT_FALSE(done.contains("resumable"));
  expect_same_run(dir.path() / "reference", s.data_dir() / id,
                  "stopped at discharge time " +
                      std::to_string(stopped["discharge_time"].get<double>()) +
                      " and resumed through the service on 2 threads");
}

TEST(ServiceDelete, LeavesNothingBehindAndALeftoverDeleteIsFinishedAtStart) {
  TempDir data("hopper_service_delete");
  {
    TestServer s([](server::ServerOptions&) {}, data.path());
    auto c = s.client();
    const std::string id = create_run(*c, tiny_scene());
    ASSERT_TRUE(wait_state(*c, id, "finished"));
    auto r = c->Delete("/api/runs/" + id);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 204) << r->body;
    EXPECT_TRUE(fs::is_empty(data.path())) << "a deleted run leaves nothing";
    const std::string live = create_run(*c, long_scene());
    ASSERT_TRUE(wait_state(*c, live, "running"));
    r = c->Delete("/api/runs/" + live);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 204) << r->body;
    EXPECT_TRUE(fs::is_empty(data.path())) << "a running run deleted leaves nothing";
  }
  // A service killed half way through a delete: the run's directory was renamed first, so it is
  // not listed as a run with missing files, and the next service removes what is left.
  const fs::path doomed = data.path() / ".deleting-0000000000ab";
  fs::create_directories(doomed / "images");
  std::ofstream(doomed / "series.csv") << "t\n1\n";
  fs::create_directories(data.path() / ".deleting-not-an-id");  // not ours: left alone
  TestServer s2([](server::ServerOptions&) {}, data.path());
  auto c = s2.client();
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u);
  EXPECT_FALSE(fs::exists(doomed));
  EXPECT_TRUE(fs::exists(data.path() / ".deleting-not-an-id"));
}

}  // namespace
}  // namespace hopper::test
