// The endpoints drawn by the render worker: /frames, images/KIND.png?t=T and the VTK files,
// rendered on demand from a run's snapshots and fields; their 404s; and an image asked for
// while its run is deleted.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "render/run_renders.hpp"
#include "tests/server/server_fixture.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

const std::string kPng("\x89PNG\r\n\x1a\n", 8);

void expect_404(const httplib::Result& r, const std::string& mention) {
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404) << r->body;
  const json j = body_json(r);
  ASSERT_TRUE(j.contains("error")) << r->body;
  EXPECT_NE(j["error"].get<std::string>().find(mention), std::string::npos) << j["error"];
}

class RenderEndpoints : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new TestServer;
    auto c = server_->client();
    id_ = create_run(*c, tiny_scene("drawn"));
    ASSERT_TRUE(wait_state(*c, id_, "finished"));
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static TestServer* server_;
  static std::string id_;
};
TestServer* RenderEndpoints::server_ = nullptr;
std::string RenderEndpoints::id_;

TEST_F(RenderEndpoints, FramesListWhatIsStored) {
  auto c = server_->client();
  auto r = c->Get("/api/runs/" + id_ + "/frames");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json f = body_json(r);
  ASSERT_TRUE(f["snapshots"].is_array());
  EXPECT_GE(f["snapshots"].size(), 3u);
  EXPECT_TRUE(std::is_sorted(f["snapshots"].begin(), f["snapshots"].end()));
  ASSERT_EQ(f["fields"].size(), 1u);
  EXPECT_NEAR(f["fields"][0].get<double>(), 1.0, 1e-6);
  EXPECT_EQ(f["image_kinds"].size(), image_kinds().size());
  for (const char* name : {"scene.json", "status.json", "series.csv", "snapshots.h5", "fields.h5"}) {
    EXPECT_TRUE(f["files"].contains(name)) << name;
  }
}

TEST_F(RenderEndpoints, ImagesOnDemandAtTheNearestTime) {
  auto c = server_->client();
  const json f = body_json(c->Get("/api/runs/" + id_ + "/frames"));
  const double latest = f["snapshots"].back();
  auto r = c->Get("/api/runs/" + id_ + "/images/particles.png");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(r->body.substr(0, 8), kPng);
  EXPECT_EQ(r->get_header_value("X-Hopper-File"), "images/particles_" + time_label(latest) + ".png");
  EXPECT_TRUE(fs::exists(server_->data_dir() / id_ / "images" / ("particles_" + time_label(latest) + ".png")));

  // t between two stored times: the nearest.
  const double a = f["snapshots"][1], b = f["snapshots"][2];
  r = c->Get("/api/runs/" + id_ + "/images/velocity_vectors.png?t=" + std::to_string(a + 0.3 * (b - a)));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Hopper-File"), "images/velocity_vectors_" + time_label(a) + ".png");

  // A field kind from the fields frame; then /frames lists what was drawn.
  r = c->Get("/api/runs/" + id_ + "/images/density.png?t=1");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->body.substr(0, 8), kPng);
  const json after = body_json(c->Get("/api/runs/" + id_ + "/frames"));
  EXPECT_TRUE(after["images"].contains("particles")) << after.dump();
  EXPECT_TRUE(after["images"].contains("density")) << after.dump();
}

TEST_F(RenderEndpoints, VtkFiles) {
  auto c = server_->client();
  for (const char* what : {"particles", "contacts", "fields"}) {
    auto r = c->Get("/api/runs/" + id_ + "/" + what + ".vtu");
    ASSERT_TRUE(r) << what;
    ASSERT_EQ(r->status, 200) << what << ": " << r->body;
    EXPECT_NE(r->body.find("<VTKFile"), std::string::npos) << what;
    EXPECT_NE(r->body.find("UnstructuredGrid"), std::string::npos) << what;
  }
  auto r = c->Get("/api/runs/" + id_ + "/particles.vtu?t=0");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("X-Hopper-File"), "particles_" + time_label(0) + ".vtu");
}

TEST_F(RenderEndpoints, Errors) {
  auto c = server_->client();
  expect_404(c->Get("/api/runs/" + id_ + "/images/portrait.png"), "portrait");
  auto r = c->Get("/api/runs/" + id_ + "/images/particles.png?t=soon");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(body_json(r).value("error", "").find("t:"), std::string::npos) << r->body;
  r = c->Get("/api/runs/" + id_ + "/images/particles.png?t=inf");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  expect_404(c->Get("/api/runs/0123456789ab/images/particles.png"), "0123456789ab");
  expect_404(c->Get("/api/runs/0123456789ab/particles.vtu"), "0123456789ab");
}

// A run with nothing stored to draw from: 404 with what is missing, not an empty image.
TEST(RenderEndpointsBare, NothingToDrawFromIs404) {
  TestServer s;
  auto c = s.client();
  json scene = tiny_scene("bare");
  scene["output"] = {{"snapshot_interval", 0}};
  scene.erase("averaging");
  const std::string id = create_run(*c, scene);
  ASSERT_TRUE(wait_state(*c, id, "finished"));
  for (const char* path : {"/images/particles.png", "/images/density.png", "/particles.vtu",
                           "/fields.vtu", "/snapshots.h5", "/fields.h5"}) {
    auto r = c->Get("/api/runs/" + id + path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path << ": " << r->body;
    EXPECT_TRUE(body_json(r).contains("error")) << path;
  }
  EXPECT_EQ(c->Get("/api/health")->status, 200);
}

// Images asked for while their run is deleted get an image or a 404, never a crash; the other
// run goes on.
TEST(RenderEndpointsBare, ImageRequestsDuringDelete) {
  TestServer s([](server::ServerOptions& o) { o.runs.max_concurrent = 2; });
  auto c = s.client();
  json scene = long_scene("doomed");
  scene["output"] = {{"snapshot_interval", 0.05}, {"contacts", true}};
  const std::string doomed = create_run(*c, scene);
  const std::string other = create_run(*c, long_scene("other"));
  ASSERT_TRUE(wait_state(*c, doomed, "running"));
  ASSERT_TRUE(eventually([&] {
    return body_json(c->Get("/api/runs/" + doomed + "/frames"))["snapshots"].size() >= 2;
  }));
  std::atomic<int> ok{0}, gone{0}, other_status{0};
  std::vector<std::thread> clients;
  for (int k = 0; k < 6; ++k) {
    clients.emplace_back([&, k] {
      auto cl = s.client();
      for (int i = 0; i < 4; ++i) {
        const char* kind = (k + i) % 2 ? "particles" : "force_network";
        auto r = cl->Get("/api/runs/" + doomed + "/images/" + kind + ".png?t=" + std::to_string(0.05 * i));
        if (r && r->status == 200) ++ok;
        else if (r && r->status == 404) ++gone;
        else ++other_status;
      }
    });
  }
  std::this_thread::sleep_for(50ms);
  auto d = c->Delete("/api/runs/" + doomed);
  for (std::thread& t : clients) t.join();
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, 204);
  EXPECT_EQ(other_status.load(), 0) << "answers other than 200/404";
  EXPECT_EQ(ok + gone, 24);
  std::printf("[ measured ] during the delete: %d images served, %d answered 404\n", ok.load(),
              gone.load());
  EXPECT_FALSE(fs::exists(s.data_dir() / doomed)) << "a render recreated the deleted directory";
  EXPECT_EQ(c->Get("/api/health")->status, 200);
  EXPECT_EQ(run_status(*c, other)["state"], "running") << run_status(*c, other).dump();
}

}  // namespace
}  // namespace hopper::test
