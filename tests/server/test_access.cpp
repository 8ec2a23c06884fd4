// Who may use the service (SPEC.md "HTTP API", access): with a token (hopper serve --token T or
// HOPPER_TOKEN) every /api/ request needs "Authorization: Bearer T", else 401 with a JSON error;
// the dashboard's own files are served without it. Binding to an address other machines reach
// without a token is refused (exit 2, saying how to set one).
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <regex>
#include <vector>

#include "tests/server/server_fixture.hpp"
#include "tests/support/process.hpp"
#include "tests/support/text_file.hpp"

namespace hopper::test {
namespace {

const std::string kToken = "s3cret-Token_42";

void expect_401(const httplib::Result& r, const std::string& what) {
  ASSERT_TRUE(r) << what;
  EXPECT_EQ(r->status, 401) << what << ": " << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << what;
  const json j = body_json(r);
  ASSERT_TRUE(j.is_object() && j.contains("error")) << what << ": " << r->body;
  EXPECT_NE(j["error"].get<std::string>().find("token"), std::string::npos) << r->body;
}

TEST(Access, EveryApiRequestNeedsTheToken) {
  TestServer s([](server::ServerOptions& o) { o.token = kToken; });
  auto c = s.client();
  // No header, a wrong token, the token without "Bearer", a longer and a shorter one.
  expect_401(c->Get("/api/health"), "no header");
  for (const std::string& h : std::vector<std::string>{"Bearer wrong", kToken, "Bearer " + kToken + "x",
                               "Bearer " + kToken.substr(0, kToken.size() - 1), "Bearer ",
                               "bearer " + kToken}) {
    expect_401(c->Get("/api/health", {{"Authorization", h}}), "Authorization: " + h);
  }
  expect_401(c->Get("/api/runs"), "list");
  expect_401(c->Post("/api/runs", tiny_scene().dump(), "application/json"), "create");
  expect_401(c->Get("/api/runs/000000000000/series.csv"), "a file of a run that is not there");
  expect_401(c->Delete("/api/runs/000000000000"), "delete");
  expect_401(c->Get("/api/no-such-route"), "an unknown route under /api/");
  // Nothing was created by the refused POST.
  EXPECT_TRUE(std::filesystem::is_empty(s.data_dir()));

  // With the token: everything as usual.
  const httplib::Headers auth = {{"Authorization", "Bearer " + kToken}};
  auto r = c->Get("/api/health", auth);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  r = c->Post("/api/runs", auth, tiny_scene().dump(), "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  const std::string id = body_json(r)["id"];
  EXPECT_TRUE(eventually([&] {
    return body_json(c->Get("/api/runs/" + id, auth)).value("state", "") == "finished";
  }));
  r = c->Get("/api/runs/" + id + "/series.csv", auth);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  expect_401(c->Get("/api/runs/" + id + "/series.csv"), "a run's file without the token");

  // The dashboard's files need no token (it asks for the token itself, web_static/auth.js).
  for (const char* path : {"/", "/app.js", "/auth.js", "/plots.js", "/style.css"}) {
    r = c->Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
  }
}

TEST(Access, WithoutATokenTheServiceIsOpenOnLoopback) {
  TestServer s;
  auto c = s.client();
  auto r = c->Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// hopper serve: a public address without a token is refused; --token and HOPPER_TOKEN work.
TEST(Access, ServeRefusesAPublicAddressWithoutAToken) {
  TempDir dir("hopper_access");
  const Process p = run_hopper({"serve", "--host", "0.0.0.0", "--port", "0", "--data",
                                (dir.path() / "runs").string()},
                               dir.path());
  EXPECT_EQ(p.exit_code, 2) << p.err;
  EXPECT_NE(p.err.find("--token"), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("HOPPER_TOKEN"), std::string::npos) << p.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "runs")) << "nothing is set up";

  const Process empty = run_hopper({"serve", "--token", "", "--port", "0"}, dir.path());
  EXPECT_EQ(empty.exit_code, 2) << empty.err;

  // The token from the environment: the service starts on a public address and refuses
  // requests without it.
  ::setenv("HOPPER_TOKEN", kToken.c_str(), 1);
  const pid_t pid = spawn_hopper({"serve", "--host", "0.0.0.0", "--port", "0", "--data",
                                  (dir.path() / "runs").string()},
                                 dir.path());
  ::unsetenv("HOPPER_TOKEN");
  ASSERT_GT(pid, 0);
  int port = -1;
  const std::regex open_line(R"(open http://127\.0\.0\.1:(\d+)/)");
  eventually([&] {
    std::smatch m;
    const std::string err = slurp(dir.path() / "stderr.txt");
    if (std::regex_search(err, m, open_line)) port = std::stoi(m[1]);
    return port > 0;
  }, 20s);
  if (port > 0) {
    httplib::Client c("127.0.0.1", port);
    auto r = c.Get("/api/health");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 401);
    r = c.Get("/api/health", {{"Authorization", "Bearer " + kToken}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
  }
  ::kill(pid, SIGTERM);
  const Process served = wait_for(pid, dir.path());
  EXPECT_GT(port, 0) << served.err;
  EXPECT_EQ(served.exit_code, 0) << served.err;
}

}  // namespace
}  // namespace hopper::test
