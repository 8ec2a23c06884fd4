// Faults under a live service: a run's directory deleted while it runs (by hand, by a cleanup
// script) fails that run with a message and nothing else: the service keeps answering and runs
// the next scene.
#include <gtest/gtest.h>

#include "tests/server/server_fixture.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

TEST(ServiceFaults, RunDirectoryDeletedUnderALiveRun) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("step", 0) > 20; }));
  // As rm -rf would, again while the run still writes into it.
  std::error_code ec;
  for (int k = 0; k < 20 && fs::exists(s.data_dir() / id); ++k) fs::remove_all(s.data_dir() / id, ec);
  ASSERT_FALSE(fs::exists(s.data_dir() / id));
  ASSERT_TRUE(wait_state(*c, id, "failed", 10s)) << run_status(*c, id).dump();
  const json st = run_status(*c, id);
  EXPECT_EQ(st["failure"], "input_output") << st.dump();
  const std::string error = st.value("error", "");
  EXPECT_NE(error.find(id), std::string::npos) << "names the run's directory: " << error;
  EXPECT_NE(error.find("no longer there"), std::string::npos) << "says what happened: " << error;
  EXPECT_EQ(st.value("resumable", true), false);
  // The service is unharmed: it answers, and the next run finishes.
  auto h = c->Get("/api/health");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  // Its thread ends just after it says failed.
  EXPECT_TRUE(eventually([&] { return body_json(c->Get("/api/health"))["active"] == 0; }));
  const std::string next = create_run(*c, tiny_scene());
  EXPECT_TRUE(wait_state(*c, next, "finished")) << run_status(*c, next).dump();
  // Deleting the failed run whose directory is gone works too.
  auto d = c->Delete("/api/runs/" + id);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, 204) << d->body;
}

}  // namespace
}  // namespace hopper::test
