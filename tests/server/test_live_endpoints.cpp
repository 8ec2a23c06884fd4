// What the dashboard's plots read while a run goes on: /probe (the fields at one grid point of
// every frame, as `hopper probe`), /series (series.csv as JSON columns from a byte offset, so a
// poller fetches only what is new), /discharge (the 10-60 % fit and Beverloo's rate, the C++
// definition of analysis/discharge.hpp), and a field image's pixel map (X-Hopper-Plot-Frame).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>

#include "analysis/discharge.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "render/image.hpp"
#include "tests/server/server_fixture.hpp"
#include "tests/support/text_file.hpp"

namespace hopper::test {
namespace {

namespace fs = std::filesystem;

void expect_error(const httplib::Result& r, int status, const std::string& mention) {
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, status) << r->body;
  const json j = body_json(r);
  ASSERT_TRUE(j.contains("error")) << r->body;
  EXPECT_NE(j["error"].get<std::string>().find(mention), std::string::npos) << j["error"];
}

// The tiny scene with frames every 0.5 (and its 1.0): 0, 0.5, 1, 1.5.
json every_scene(const std::string& name) {
  json s = tiny_scene(name);
  s["averaging"]["every"] = 0.5;
  return s;
}

class LiveEndpoints : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new TestServer;
    auto c = server_->client();
    id_ = create_run(*c, every_scene("live"));
    ASSERT_TRUE(wait_state(*c, id_, "finished"));
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static TestServer* server_;
  static std::string id_;
};
TestServer* LiveEndpoints::server_ = nullptr;
std::string LiveEndpoints::id_;

TEST_F(LiveEndpoints, ProbeGivesEveryFrameAtTheNearestGridPoint) {
  auto c = server_->client();
  auto r = c->Get("/api/runs/" + id_ + "/probe?r=0.6&z=1.1");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  const json j = body_json(r);
  EXPECT_EQ(j["r"], 0.6);
  EXPECT_EQ(j["z"], 1.1);
  EXPECT_EQ(j["grid_r"], 0.5);  // the default grid: spacing 0.5
  EXPECT_EQ(j["grid_z"], 1.0);
  const std::string path = (server_->data_dir() / id_ / "fields.h5").string();
  const std::vector<FieldFrameInfo> stored = list_field_frames(path);
  ASSERT_EQ(stored.size(), 4u);
  ASSERT_EQ(j["frames"].size(), 4u);
  const FieldsGrid grid = read_fields_grid(path);
  const std::size_t at = 2 * grid.r.size() + 1;
  for (std::size_t f = 0; f < stored.size(); ++f) {
    const StoredFieldFrame whole = read_field_frame(path, stored[f].key);
    EXPECT_EQ(j["frames"][f]["discharge_time"], stored[f].discharge_time);
    EXPECT_EQ(j["frames"][f]["density"], whole.frame.density[at]);
    EXPECT_EQ(j["frames"][f]["velocity"][2], whole.frame.velocity[at * 3 + 2]);
    EXPECT_FALSE(j["frames"][f].contains("stress"));  // averaging.fields: density, velocity
  }
}

TEST_F(LiveEndpoints, ProbeErrors) {
  auto c = server_->client();
  const std::string base = "/api/runs/" + id_ + "/probe";
  expect_error(c->Get(base + "?r=abc&z=1"), 400, "r: must be a number");
  expect_error(c->Get(base + "?r=1&z=nan"), 400, "z: must be a number");
  expect_error(c->Get(base + "?r=1&z=1e9"), 400, "z: must be on the fields grid");
  expect_error(c->Get(base + "?r=-2&z=1"), 400, "r: must be on the fields grid");
  expect_error(c->Get(base + "?z=1"), 400, "r: required");
  expect_error(c->Get("/api/runs/0123456789ab/probe?r=1&z=1"), 404, "0123456789ab");

  json bare = tiny_scene("bare");
  bare.erase("averaging");
  const std::string id = create_run(*c, bare);
  ASSERT_TRUE(wait_state(*c, id, "finished"));
  expect_error(c->Get("/api/runs/" + id + "/probe?r=1&z=1"), 404, "no fields.h5");
}

// The whole series from 0, then from its `next` nothing more (the run has ended); a chunk from
// the middle is the rest of the rows; columns picked; bad offsets refused.
TEST_F(LiveEndpoints, SeriesFromAnOffset) {
  auto c = server_->client();
  const std::string base = "/api/runs/" + id_ + "/series";
  auto r = c->Get(base);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json all = body_json(r);
  const std::vector<SeriesRow> rows =
      read_series((server_->data_dir() / id_ / "series.csv").string());
  ASSERT_EQ(all["rows"], rows.size());
  EXPECT_EQ(all["columns"][0], "time");
  EXPECT_EQ(all["columns"].back(), "mass");
  EXPECT_EQ(all["more"], false);
  EXPECT_EQ(all["next"], fs::file_size(server_->data_dir() / id_ / "series.csv"));
  for (std::size_t k = 0; k < rows.size(); ++k) {
    EXPECT_EQ(all["data"]["time"][k], rows[k].time);
    EXPECT_EQ(all["data"]["discharged"][k], static_cast<double>(rows[k].discharged));
    EXPECT_EQ(all["data"]["wall_force_z"][k], rows[k].wall_force.z());
  }
  // A resting bed's wall force balances its weight: mass |g| against -wall_force_z at t = 0.
  EXPECT_GT(all["data"]["mass"][0].get<double>(), 100);

  r = c->Get(base + "?from=" + std::to_string(all["next"].get<std::uint64_t>()));
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_json(r)["rows"], 0);

  // From the start of the third row: the rows after the first two.
  const std::string text = slurp(server_->data_dir() / id_ / "series.csv");
  std::size_t third = text.find('\n');
  third = text.find('\n', text.find('\n', third + 1) + 1) + 1;
  r = c->Get(base + "?from=" + std::to_string(third) + "&columns=time,particles");
  ASSERT_EQ(r->status, 200) << r->body;
  const json part = body_json(r);
  EXPECT_EQ(part["rows"], rows.size() - 2);
  EXPECT_EQ(part["columns"], json({"time", "particles"}));
  EXPECT_EQ(part["data"].size(), 2u);
  EXPECT_EQ(part["data"]["time"][0], rows[2].time);

  expect_error(c->Get(base + "?from=" + std::to_string(third + 1)), 400, "not the start of a row");
  expect_error(c->Get(base + "?from=5"), 400, "inside the header");
  expect_error(c->Get(base + "?from=99999999"), 400, "past the end");
  expect_error(c->Get(base + "?from=-1"), 400, "from:");
  expect_error(c->Get(base + "?columns=time,speed"), 400, "speed");
}

TEST_F(LiveEndpoints, AFieldImageCarriesItsPixelMap) {
  auto c = server_->client();
  for (int pass = 0; pass < 2; ++pass) {  // drawn, then from the file
    auto r = c->Get("/api/runs/" + id_ + "/images/density.png?t=1");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    ASSERT_TRUE(r->has_header("X-Hopper-Plot-Frame")) << pass;
    const json f = json::parse(r->get_header_value("X-Hopper-Plot-Frame"));
    EXPECT_EQ(f["width"], 64);
    EXPECT_EQ(f["height"], 64);
    EXPECT_NEAR(f["x_min"].get<double>(), -f["x_max"].get<double>(), 1e-12);  // mirrored
    EXPECT_LT(f["z_min"].get<double>(), 0.0);  // the grid from z = 0, padded
    EXPECT_GT(f["world_per_pixel"].get<double>(), 0);
    // The pixel map's inverse puts the image centre at the world centre.
    PlotFrame p;
    p.width = 64;
    p.height = 64;
    p.center_x = f["center_x"];
    p.center_z = f["center_z"];
    p.world_per_pixel = f["world_per_pixel"];
    const double x = p.center_x + (20 + 0.5 - 32) * p.world_per_pixel;
    const double z = p.center_z + (32 - 40 - 0.5) * p.world_per_pixel;
    EXPECT_EQ(p.to_pixel(x, z), (std::array<int, 2>{20, 40}));
  }
  auto r = c->Get("/api/runs/" + id_ + "/images/particles.png?t=1");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_FALSE(r->has_header("X-Hopper-Plot-Frame"));
}

// The fit over 10-60 % discharged and Beverloo's rate of a run directory made by hand (a series
// of known slope, 20 per time unit from t = 1): the same numbers analysis/discharge.hpp gives.
TEST(LiveDischarge, TheFitAndBeverlooOfAHandMadeRun) {
  TempDir data{"hopper_live_discharge"};
  const std::string id = "0123456789ab";
  const fs::path dir = data.path() / id;
  fs::create_directories(dir);
  json scene = tiny_scene("made");
  scene["particles"]["fill"]["count"] = 1000;
  const LoadedScene loaded = parse_scene(scene, "");
  write_json_file((dir / "scene.json").string(), loaded.resolved);
  RunStatus st;
  st.state = RunState::Finished;
  st.extra["packing"] = {{"bulk_density", 1.1}, {"packing_fraction", 0.58}};
  write_status(dir.string(), st);
  std::vector<DischargePoint> points;
  {
    SeriesWriter w((dir / "series.csv").string());
    for (int k = 0; k <= 600; ++k) {
      SeriesRow row;
      row.time = 0.1 * k;
      row.stage = row.time < 0.5 ? 0 : 1;
      row.discharged =
          row.time < 1 ? 0 : std::min<std::int64_t>(1000, std::llround(20 * (row.time - 1)));
      row.particles = 1000 - row.discharged;
      row.discharge_time = row.stage == 1 ? row.time - 0.5 : row.time;
      w.append(row);
      points.push_back({row.time, static_cast<double>(row.discharged)});
    }
  }
  TestServer s([](server::ServerOptions&) {}, data.path());
  auto c = s.client();
  auto r = c->Get("/api/runs/" + id + "/discharge");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json d = body_json(r);
  const DischargeFit fit = fit_discharge_rate(points, 1000);
  ASSERT_TRUE(fit.reached);
  EXPECT_EQ(d["initial"], 1000);
  EXPECT_EQ(d["fit"]["reached"], true);
  EXPECT_EQ(d["fit"]["rate"], fit.rate);
  EXPECT_NEAR(fit.rate, 20, 0.05);
  EXPECT_EQ(d["fit"]["t_begin"], fit.t_begin);
  EXPECT_EQ(d["fit"]["mean_time"], fit.mean_time);
  EXPECT_EQ(d["fit"]["mean_discharged"], fit.mean_discharged);
  const FillDef& fill = loaded.scene.particles.fill;
  const double w = beverloo_rate(
      1.1, 3.0,
      uniform_size_moments(fill.diameter_min, fill.diameter_max, loaded.scene.material.density));
  ASSERT_TRUE(std::isfinite(w));
  EXPECT_EQ(d["beverloo"]["rate"], w);
  EXPECT_EQ(d["beverloo"]["C"], 0.58);
  EXPECT_EQ(d["beverloo"]["k"], 1.5);
  EXPECT_EQ(d["beverloo"]["bulk_density"], 1.1);
  EXPECT_EQ(d["opening_stage"], 1);
  EXPECT_NEAR(d["opened_at"].get<double>(), 0.5, 1e-9);
  EXPECT_EQ(d["gravity"], json({0, 0, -1}));
}

}  // namespace
}  // namespace hopper::test
