// The HTTP API of SPEC.md endpoint by endpoint, with every error answer: JSON {"error"} with
// the status that fits, and no path that reaches a file it should not.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>

#include "io/run_files.hpp"
#include "server/run_id.hpp"
#include "tests/server/server_fixture.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

// An error answer: the status, JSON with a non-empty "error" that contains `mention`.
void expect_error(const httplib::Result& r, int status, const std::string& mention = "") {
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << r->body;
  const json j = body_json(r);
  ASSERT_TRUE(j.is_object() && j.contains("error") && j["error"].is_string()) << r->body;
  EXPECT_FALSE(j["error"].get<std::string>().empty());
  if (!mention.empty()) {
    EXPECT_NE(j["error"].get<std::string>().find(mention), std::string::npos)
        << "the error should name " << mention << ": " << j["error"];
  }
}

TEST(RunId, ShapeAndCheck) {
  const std::string id = server::new_run_id();
  EXPECT_TRUE(std::regex_match(id, std::regex("[0-9a-f]{12}"))) << id;
  EXPECT_TRUE(server::is_run_id(id));
  for (const char* bad : {"", "..", "../../etc", "0123456789ab/", "0123456789AB", "0123456789a",
                          "0123456789abc", "%2e%2e%2f0000", "0123456789a\0"}) {
    EXPECT_FALSE(server::is_run_id(bad)) << bad;
  }
  EXPECT_FALSE(server::is_run_id(std::string("0123456789a\0", 12)));
}

TEST(Api, HealthAndPresets) {
  TestServer s;
  auto c = s.client();
  auto r = c->Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(r).value("status", ""), "ok");

  r = c->Get("/api/presets");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json p = body_json(r);
  ASSERT_TRUE(p.is_array());
  std::vector<std::string> names;
  for (const json& e : p) {
    names.push_back(e.value("name", ""));
    EXPECT_TRUE(e["scene"].is_object());
  }
  EXPECT_NE(std::find(names.begin(), names.end(), "hopper-small"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "hopper-paper"), names.end());
}

TEST(Api, RunToTheEndWithItsFiles) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, tiny_scene("first"));
  ASSERT_TRUE(server::is_run_id(id)) << id;
  ASSERT_TRUE(wait_state(*c, id, "finished")) << run_status(*c, id).dump();

  const json st = run_status(*c, id);
  EXPECT_EQ(st["id"], id);
  EXPECT_EQ(st["name"], "first");
  EXPECT_DOUBLE_EQ(st["progress"].get<double>(), 1.0);
  EXPECT_GT(st["step"].get<std::int64_t>(), 1000);
  EXPECT_NEAR(st["time"].get<double>(), 2.0, 0.01);
  for (const char* k : {"stage", "particles", "discharged", "discharge_time"}) {
    EXPECT_TRUE(st.contains(k)) << k;
  }

  auto r = c->Get("/api/runs");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json list = body_json(r);
  ASSERT_TRUE(list.is_array());
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["id"], id);
  EXPECT_EQ(list[0]["state"], "finished");

  r = c->Get("/api/runs/" + id + "/scene.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(r).value("name", ""), "first");
  r = c->Get("/api/runs/" + id + "/series.csv");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body.rfind("time,stage,particles,discharged,kinetic_energy,wall_force_x,", 0), 0u);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/csv");
  for (const char* f : {"snapshots.h5", "fields.h5"}) {
    r = c->Get("/api/runs/" + id + "/" + f);
    ASSERT_TRUE(r) << f;
    EXPECT_EQ(r->status, 200) << f;
    EXPECT_EQ(r->body.substr(0, 8), std::string("\x89HDF\r\n\x1a\n", 8)) << f;
    EXPECT_EQ(r->body.size(), fs::file_size(s.data_dir() / id / f)) << f;
  }
  r = c->Get("/api/runs/" + id + "/status.json");
  ASSERT_TRUE(r);
  EXPECT_EQ(body_json(r).value("state", ""), "finished");
}

TEST(Api, PresetWithOverrides) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(
      *c, {{"preset", "hopper-small"},
           {"set", {{"particles.fill.count", 120}, {"stages.2.max_duration", 12}}}});
  ASSERT_FALSE(id.empty());
  const json st = run_status(*c, id);
  EXPECT_EQ(st["name"], "hopper-small");
  const json scene = read_json_file((s.data_dir() / id / "scene.json").string());
  EXPECT_EQ(scene["particles"]["fill"]["count"], 120);
  EXPECT_EQ(scene["stages"][2]["max_duration"], 12.0);
  EXPECT_EQ(scene["preset"], "hopper-small");
  EXPECT_EQ(c->Post("/api/runs/" + id + "/stop", "", "application/json")->status, 200);
}

TEST(Api, BadRequestsNameWhatIsWrong) {
  TestServer s([](server::ServerOptions& o) {
    o.max_body = 16 * 1024;
    o.runs.max_particles = 1000;
  });
  auto c = s.client();
  const auto post = [&](const std::string& body) {
    return c->Post("/api/runs", body, "application/json");
  };
  expect_error(post("{\"name\": "), 400, "malformed JSON");
  expect_error(post("[1, 2]"), 400, "JSON object");
  json bad = tiny_scene();
  bad["material"] = {{"poisson_ratio", 0.7}};
  expect_error(post(bad.dump()), 400, "material.poisson_ratio");
  bad = tiny_scene();
  bad["stages"][1]["duration"] = -1;
  expect_error(post(bad.dump()), 400, "stages.1.duration");
  bad = tiny_scene();
  bad["colour"] = "red";
  expect_error(post(bad.dump()), 400, "colour");
  expect_error(post(json{{"preset", "no-such-preset"}}.dump()), 400, "preset");
  expect_error(post(json{{"preset", "../scenes/hopper-small"}}.dump()), 400, "preset");
  expect_error(post(json{{"preset", "hopper-small"}, {"name", "x"}}.dump()), 400, "name");
  expect_error(post(json{{"preset", "hopper-small"}, {"set", {{"hopper.diameter", -3}}}}.dump()),
               400, "hopper.diameter");
  expect_error(post(json{{"preset", "hopper-small"}, {"set", "hopper.diameter=3"}}.dump()), 400,
               "set");
  // A client may not make the service read a file of its choosing.
  bad = tiny_scene();
  bad["particles"] = {{"file", "/etc/passwd"}};
  expect_error(post(bad.dump()), 400, "particles.file");
  expect_error(
      post(json{{"preset", "hopper-small"}, {"set", {{"particles", {{"file", "/etc/hosts"}}}}}}
               .dump()),
      400, "particles.file");
  // Bounds: particles, then the body itself.
  expect_error(post(json{{"preset", "hopper-small"}}.dump()), 413, "particles.fill.count");
  bad = tiny_scene();
  bad["description"] = std::string(20 * 1024, 'x');
  expect_error(post(bad.dump()), 413);
  // Nothing above was created.
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u);
  EXPECT_TRUE(fs::is_empty(s.data_dir()));
}

TEST(Api, UnknownRunsAndRoutes) {
  TestServer s;
  auto c = s.client();
  const std::string absent = "0123456789ab";
  expect_error(c->Get("/api/runs/" + absent), 404, absent);
  expect_error(c->Get("/api/runs/not-an-id"), 404);
  expect_error(c->Delete("/api/runs/" + absent), 404);
  expect_error(c->Post("/api/runs/" + absent + "/pause", "", "application/json"), 404);
  expect_error(c->Get("/api/runs/" + absent + "/series.csv"), 404);
  expect_error(c->Get("/api/runs/" + absent + "/frames"), 404);
  expect_error(c->Get("/api/runs/" + absent + "/images/particles.png"), 404);
  expect_error(c->Get("/api/nothing"), 404);
  expect_error(c->Get("/api/runs/" + absent + "/passwd"), 404);
}

TEST(Api, WrongStateIs409) {
  TestServer s;
  auto c = s.client();
  const std::string done = create_run(*c, tiny_scene());
  ASSERT_TRUE(wait_state(*c, done, "finished"));
  for (const char* action : {"pause", "resume", "stop"}) {
    expect_error(c->Post("/api/runs/" + done + "/" + action, "", "application/json"), 409,
                 "finished");
  }
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  expect_error(c->Post("/api/runs/" + id + "/resume", "", "application/json"), 409, "running");
  EXPECT_EQ(c->Post("/api/runs/" + id + "/pause", "", "application/json")->status, 200);
  expect_error(c->Post("/api/runs/" + id + "/pause", "", "application/json"), 409, "paused");
  EXPECT_EQ(c->Post("/api/runs/" + id + "/stop", "", "application/json")->status, 200);
  expect_error(c->Post("/api/runs/" + id + "/stop", "", "application/json"), 409, "stopped");
}

TEST(Api, RunLimits) {
  // One simulated at a time, one waiting, three stored.
  TestServer s([](server::ServerOptions& o) {
    o.runs.max_concurrent = 1;
    o.runs.max_queued = 1;
    o.runs.max_runs = 3;
  });
  auto c = s.client();
  const std::string a = create_run(*c, long_scene("a"));
  const std::string b = create_run(*c, long_scene("b"));
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_EQ(run_status(*c, b)["state"], "queued");
  EXPECT_EQ(read_status((s.data_dir() / b).string()).state, RunState::Queued);
  expect_error(c->Post("/api/runs", long_scene("c").dump(), "application/json"), 503, "waiting");

  // A queued run stops at once; then a third fits the queue, and a fourth hits the stored limit.
  auto r = c->Post("/api/runs/" + b + "/stop", "", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(r)["state"], "stopped");
  EXPECT_EQ(read_status((s.data_dir() / b).string()).state, RunState::Stopped);
  const std::string d = create_run(*c, long_scene("d"));
  ASSERT_FALSE(d.empty());
  expect_error(c->Post("/api/runs", tiny_scene("e").dump(), "application/json"), 429, "delete");

  // Deleting the running one lets the queued one start.
  EXPECT_EQ(c->Delete("/api/runs/" + a)->status, 204);
  EXPECT_TRUE(wait_state(*c, d, "running", 10s)) << run_status(*c, d).dump();
  EXPECT_EQ(c->Delete("/api/runs/" + d)->status, 204);
}

TEST(Api, DeleteStopsAndRemoves) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, long_scene());
  ASSERT_TRUE(wait_state(*c, id, "running"));
  ASSERT_TRUE(eventually([&] { return run_status(*c, id).value("step", 0) > 10; }));
  ASSERT_TRUE(fs::exists(s.data_dir() / id / "series.csv"));
  auto r = c->Delete("/api/runs/" + id);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 204);
  EXPECT_TRUE(r->body.empty());
  EXPECT_FALSE(fs::exists(s.data_dir() / id));
  expect_error(c->Get("/api/runs/" + id), 404);
  expect_error(c->Delete("/api/runs/" + id), 404);
  EXPECT_EQ(body_json(c->Get("/api/runs")).size(), 0u);
}

TEST(Api, NoPathEscapes) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, tiny_scene());
  ASSERT_TRUE(wait_state(*c, id, "finished"));
  // Secrets next to the run, in the data directory and above it.
  const std::string token = "SECRET-7f3a9c";
  for (const fs::path& p : {s.data_dir() / "secret.txt", s.data_dir().parent_path() / "secret.txt",
                            s.data_dir() / id / "secret.txt"}) {
    std::ofstream(p) << token;
  }
  const std::vector<std::string> attempts = {
      "/api/runs/../secret.txt",
      "/api/runs/..%2Fsecret.txt",
      "/api/runs/%2e%2e%2fsecret.txt",
      "/api/runs/%2E%2E/secret.txt",
      "/api/runs/%252e%252e%252fsecret.txt",
      "/api/runs/..%252Fsecret.txt",
      "/api/runs/" + id + "/secret.txt",
      "/api/runs/" + id + "/..%2Fsecret.txt",
      "/api/runs/" + id + "/%2e%2e/" + id + "/secret.txt",
      "/api/runs/" + id + "%2F..%2F..%2Fsecret.txt",
      "/api/runs/" + id + "/images/..%2F..%2Fsecret.png",
      "/api/runs/" + id + "/images/%2e%2e%2fsecret.txt%00.png",
      "/api/runs/" + id + "/../../secret.txt",
      "/api/runs/" + id + "/series.csv/../secret.txt",
      "/api/runs/" + id + "/series.csv%00../secret.txt",
      "/../secret.txt",
      "/%2e%2e/secret.txt",
      "/%2e%2e%2f%2e%2e%2fsecret.txt",
      "/..%2F..%2FCMakeLists.txt",
      "/app.js/..%2F..%2FCMakeLists.txt",
      "/%2e%2e/CMakeLists.txt",
      "/web_static/index.html",
      "/index.html%00.txt",
      "/style.css%2F..%2F..%2FCMakeLists.txt",
  };
  for (const std::string& target : attempts) {
    const std::string answer = raw_get(s.port(), target);
    const int status = raw_status(answer);
    EXPECT_TRUE(status == 404 || status == 400) << target << " -> " << status;
    EXPECT_EQ(answer.find(token), std::string::npos) << target << " leaked the secret";
    EXPECT_EQ(answer.find("cmake_minimum_required"), std::string::npos) << target;
    const json j = json::parse(raw_body(answer), nullptr, false);
    EXPECT_TRUE(j.is_object() && j.contains("error")) << target << ": " << raw_body(answer);
  }
  EXPECT_EQ(c->Get("/api/health")->status, 200);  // and the service is fine
}

TEST(Api, Dashboard) {
  TestServer s;
  auto c = s.client();
  auto r = c->Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(r->body.find("app.js"), std::string::npos);
  for (const char* f : {"/index.html", "/app.js", "/style.css"}) {
    r = c->Get(f);
    ASSERT_TRUE(r) << f;
    EXPECT_EQ(r->status, 200) << f;
    EXPECT_FALSE(r->body.empty()) << f;
  }
  expect_error(c->Get("/other.js"), 404);
}

// A client that goes away in the middle of a big download harms nothing; the file still comes
// whole to the next.
TEST(Api, ClientLeavingMidDownload) {
  TestServer s;
  auto c = s.client();
  const std::string id = create_run(*c, tiny_scene());
  ASSERT_TRUE(wait_state(*c, id, "finished"));
  const std::string other = create_run(*c, long_scene("other"));
  ASSERT_TRUE(wait_state(*c, other, "running"));
  // A big series.csv (the test stands in for a long run's): 24 MB.
  const fs::path big = s.data_dir() / id / "series.csv";
  {
    std::ofstream out(big, std::ios::binary);
    const std::string line(1023, '7');
    for (int i = 0; i < 24 * 1024; ++i) out << line << '\n';
  }
  const auto size = fs::file_size(big);
  for (int k = 0; k < 6; ++k) {
    const int fd = connect_to(s.port());
    ASSERT_GE(fd, 0);
    const std::string req = "GET /api/runs/" + id + "/series.csv HTTP/1.1\r\nHost: x\r\n\r\n";
    ::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
    char buf[2048];
    ASSERT_GT(::recv(fd, buf, sizeof buf, 0), 0);
    ::close(fd);  // gone, with most of the file unsent
  }
  auto r = c->Get("/api/runs/" + id + "/series.csv");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body.size(), size);
  EXPECT_EQ(c->Get("/api/health")->status, 200);
  const json st = run_status(*c, other);
  EXPECT_EQ(st["state"], "running") << "the other run was harmed";
  EXPECT_EQ(c->Delete("/api/runs/" + other)->status, 204);
}


// Found by fuzz/fuzz_http: a path (or a run id, a query value) that is not UTF-8 made the JSON
// error answer throw in the error handler, which ended the service. Now: a JSON error with the
// bytes replaced, and the service goes on.
TEST(Api, BytesThatAreNotUtf8AreAnsweredAsJsonErrors) {
  TestServer s;
  for (const std::string& target : {std::string("/\xc5\xc5/api/runs"), std::string("/api/runs/\xff\xfe"),
                                   std::string("/api/runs/\xc5\xc5\xc5\xc5\xc5\xc5\xc5\xc5\xc5\xc5\xc5\xc5/frames"),
                                   std::string("/api/runs/000000000000/images/\xe2\x28\xa1.png")}) {
    const std::string answer = raw_get(s.port(), target);
    const int status = raw_status(answer);
    EXPECT_TRUE(status == 404 || status == 400) << answer;
    const json j = json::parse(raw_body(answer), nullptr, false);
    EXPECT_TRUE(j.is_object() && j.contains("error")) << answer;
  }
  auto c = s.client();
  auto r = c->Get("/api/health");
  ASSERT_TRUE(r) << "the service is gone";
  EXPECT_EQ(r->status, 200);
}

// Found by fuzz/fuzz_http (twice): an error answer to a request with a Range header was cut to
// the range (httplib applies it to any routed answer and to its error handler's), leaving half
// a JSON object. Each way an error answer is made: a handler's refusal, no route at all (the
// error handler), the token check before routing.
TEST(Api, AnErrorAnswerIsWholeWhateverRangeWasAsked) {
  const auto expect_whole = [](int port, const std::string& target, int status) {
    const std::string answer =
        raw_http(port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                       "Range: bytes=0-9\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(raw_status(answer), status) << answer;
    const json j = json::parse(raw_body(answer), nullptr, false);
    EXPECT_TRUE(j.is_object() && j.contains("error")) << answer;
    EXPECT_EQ(answer.find("Content-Range"), std::string::npos) << answer;
  };
  TestServer s;
  expect_whole(s.port(), "/api/runs/000000000000/snapshots.h5", 404);
  expect_whole(s.port(), "/\xc5\xc5\xc5/api/runs/000000000000/snapshots.h5", 404);
  expect_whole(s.port(), "/no/such/path/at/all/in/this/service", 404);
  TestServer guarded([](server::ServerOptions& o) { o.token = "a-token-of-this-service-1234567"; });
  expect_whole(guarded.port(), "/api/runs", 401);
}

}  // namespace
}  // namespace hopper::test
