// run_renders.hpp on run directories: labels and kinds, list_run_frames, ensure_run_image and
// ensure_run_vtu on a synthetic run directory, and a small run that renders at render.times on
// its render thread without changing the simulation.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "render/image.hpp"
#include "render/run_renders.hpp"
#include "tests/render/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;

std::string text_of(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(RunRenders, TimeLabels) {
  EXPECT_EQ(time_label(60), "60");
  EXPECT_EQ(time_label(60.5), "60.5");
  EXPECT_EQ(time_label(0.25), "0.25");
  EXPECT_EQ(time_label(0), "0");
  EXPECT_EQ(time_label(-0.0), "0");
  EXPECT_EQ(time_label(9.9999999), "10");   // rounded to 1e-6
  EXPECT_EQ(time_label(10.0000004), "10");
  EXPECT_EQ(time_label(1.2345678), "1.234568");
}

TEST(RunRenders, KindsAreSpecsInItsOrder) {
  const std::vector<std::string> want = {
      "particles", "velocity_vectors",     "force_network",       "weighting_function",
      "density",   "velocity_field",       "stress_zz",           "stress_rr",
      "stress_rz", "couple_stress_rtheta", "couple_stress_ztheta"};
  EXPECT_EQ(image_kinds(), want);
  int particle = 0, field = 0;
  for (const std::string& k : want) {
    EXPECT_TRUE(is_image_kind(k));
    particle += is_particle_kind(k);
    field += is_field_kind(k);
    EXPECT_FALSE(is_particle_kind(k) && is_field_kind(k));
  }
  EXPECT_EQ(particle, 3);
  EXPECT_EQ(field, 7);
  EXPECT_FALSE(is_image_kind("speed"));
  EXPECT_FALSE(is_field_kind("weighting_function"));
}

// A run directory made by hand: scene.json (a hopper of radius 5, images 160 x 120),
// snapshots at discharge times 5 (no contacts) and 10 (with), a fields frame at 10.
void make_run_dir(const fs::path& dir) {
  write_json_file((dir / "scene.json").string(),
                  {{"name", "synthetic"},
                   {"particles", {{"fill", {{"count", 10}}}}},
                   {"stages", {{{"duration", 1.0}}}},
                   {"hopper", {{"diameter", 10.0}, {"orifice_diameter", 3.0}, {"height", 12.0}}},
                   {"averaging", {{"kernel", "sb"}, {"spatial_width", 2.0}, {"temporal_width", 1.0}}},
                   {"render", {{"times", {10.0}}, {"images", {"particles"}}, {"width", 160},
                               {"height", 120}, {"color_by", "speed"}}}});
  SnapshotWriter w((dir / "snapshots.h5").string());
  Snapshot early = test::synthetic_snapshot();
  early.discharge_time = 5;
  early.time = 30;
  early.has_contacts = false;
  early.contacts.clear();
  w.append(early);
  w.append(test::synthetic_snapshot());
  const FieldFrame f = test::synthetic_frame();
  FieldsWriter fw((dir / "fields.h5").string(), f.r, f.z, FieldsFileAttributes{});
  FrameAttributes a;
  a.requested_time = 10;
  fw.append(f, a);
}

TEST(RunRenders, EnsureRunImageRendersOnceAtTheNearestStoredTime) {
  test::TempDir dir("hopper_run_renders");
  make_run_dir(dir.path());
  const std::string run = dir.path().string();
  const std::string p = ensure_run_image(run, "particles", 9.0);
  EXPECT_EQ(p, (dir.path() / "images" / "particles_10.png").string());
  const Image img = read_png(p);
  EXPECT_EQ(img.width, 160);
  EXPECT_EQ(img.height, 120);
  // Already there: the same file, not drawn again.
  const auto when = fs::last_write_time(p);
  EXPECT_EQ(ensure_run_image(run, "particles", 10.4), p);
  EXPECT_EQ(fs::last_write_time(p), when);
  // Nearest: 6 -> the snapshot at 5; none -> the latest.
  EXPECT_EQ(fs::path(ensure_run_image(run, "velocity_vectors", 6.0)).filename(), "velocity_vectors_5.png");
  EXPECT_EQ(fs::path(ensure_run_image(run, "velocity_vectors", std::nullopt)).filename(),
            "velocity_vectors_10.png");
  // force_network needs contacts: the snapshot at 5 has none.
  EXPECT_THROW(ensure_run_image(run, "force_network", 5.0), RenderInputError);
  EXPECT_NO_THROW(ensure_run_image(run, "force_network", 10.0));
  for (const std::string& kind : image_kinds()) {
    SCOPED_TRACE(kind);
    const std::string path = ensure_run_image(run, kind, 10.0);
    EXPECT_EQ(fs::path(path).filename(), kind + "_10.png");
    EXPECT_TRUE(fs::exists(path));
  }
  EXPECT_THROW(ensure_run_image(run, "no_such_kind", 10.0), RenderInputError);

  const RunFrames frames = list_run_frames(run);
  EXPECT_EQ(frames.snapshots, (std::vector<double>{5, 10}));
  EXPECT_EQ(frames.fields, (std::vector<double>{10}));
  EXPECT_EQ(frames.images.size(), image_kinds().size());
  EXPECT_EQ(frames.images.at("velocity_vectors"), (std::vector<double>{5, 10}));
  EXPECT_EQ(frames.images.at("stress_zz"), (std::vector<double>{10}));
}

// A run that settled before it opened its orifice: the settle snapshots carry their time since
// the start as discharge time (SPEC.md) and must not be taken for the discharge's.
TEST(RunRenders, SnapshotsBeforeTheOpeningAreNotTakenForTheDischarge) {
  test::TempDir dir("hopper_run_renders");
  make_run_dir(dir.path());
  {
    SnapshotWriter w((dir.path() / "snapshots.h5").string());  // replaces the file
    const double opened = 12;
    for (double t : {0.0, 5.0, 10.0, 12.0, 17.0}) {
      Snapshot s = test::synthetic_snapshot();
      s.time = t;
      s.discharge_time = t >= opened ? t - opened : t;
      w.append(s);
    }
  }
  const std::string run = dir.path().string();
  const RunFrames frames = list_run_frames(run);
  EXPECT_EQ(frames.snapshots, (std::vector<double>{0, 5}));  // discharge times 0 and 5 only
  // Latest: discharge time 5 (t = 17), not the settle snapshot at t = 10.
  EXPECT_EQ(fs::path(ensure_run_image(run, "particles", std::nullopt)).filename(),
            "particles_5.png");
  // T = 9: nearest on the discharge clock is 5, not the settle snapshot at 10.
  EXPECT_EQ(fs::path(ensure_run_vtu(run, "particles", 9.0)).filename(), "particles_5.vtu");
}

TEST(RunRenders, MissingInputsAreInputErrors) {
  test::TempDir dir("hopper_run_renders");
  const std::string run = dir.path().string();
  EXPECT_THROW(ensure_run_image(run, "particles", 1.0), RenderInputError);  // no scene.json
  write_json_file((dir.path() / "scene.json").string(),
                  {{"name", "empty"},
                   {"particles", {{"list", {{{"position", {0.0, 0.0, 0.0}}, {"diameter", 1.0}}}}}},
                   {"stages", {{{"duration", 1.0}}}}});
  EXPECT_THROW(ensure_run_image(run, "particles", 1.0), RenderInputError);
  EXPECT_THROW(ensure_run_image(run, "density", 1.0), RenderInputError);
  EXPECT_THROW(ensure_run_vtu(run, "fields", 1.0), RenderInputError);
  EXPECT_THROW(ensure_run_vtu(run, "pressure", 1.0), RenderInputError);
  // weighting_function needs only the settings.
  EXPECT_EQ(fs::path(ensure_run_image(run, "weighting_function", 2.5)).filename(),
            "weighting_function_2.5.png");
}

TEST(RunRenders, EnsureRunVtuWritesTheFileAndItsCollection) {
  test::TempDir dir("hopper_run_renders");
  make_run_dir(dir.path());
  const std::string run = dir.path().string();
  EXPECT_EQ(fs::path(ensure_run_vtu(run, "particles", 4.0)).filename(), "particles_5.vtu");
  EXPECT_EQ(fs::path(ensure_run_vtu(run, "particles", std::nullopt)).filename(), "particles_10.vtu");
  EXPECT_EQ(fs::path(ensure_run_vtu(run, "contacts", 10.0)).filename(), "contacts_10.vtu");
  EXPECT_THROW(ensure_run_vtu(run, "contacts", 5.0), RenderInputError);  // no contacts there
  EXPECT_EQ(fs::path(ensure_run_vtu(run, "fields", 0.0)).filename(), "fields_10.vtu");
  const std::string pvd = text_of(dir.path() / "particles.pvd");
  EXPECT_NE(pvd.find("file=\"particles_5.vtu\""), std::string::npos);
  EXPECT_NE(pvd.find("file=\"particles_10.vtu\""), std::string::npos);
  EXPECT_LT(pvd.find("particles_5.vtu"), pvd.find("particles_10.vtu"));
  EXPECT_NE(text_of(dir.path() / "contacts.pvd").find("contacts_10.vtu"), std::string::npos);
  EXPECT_NE(text_of(dir.path() / "fields.pvd").find("timestep=\"10\""), std::string::npos);
}

// About 80 spheres in a hopper of diameter 6, a short fill and a short discharge; render.times
// 0.1 and 0.3 (discharge time), averaging at 0.3; no regular snapshot at those times and
// output.contacts false, so the run must take its own with contacts.
nlohmann::json small_scene(bool render) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "name": "render-run",
    "seed": 7,
    "hopper": {"diameter": 6, "orifice_diameter": 2.5, "height": 12},
    "particles": {"fill": {"count": 80, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 0.3}, {"name": "discharge", "open_orifice": true, "duration": 0.4}],
    "output": {"snapshot_interval": 0.25, "contacts": false, "series_interval": 0.05},
    "averaging": {"kernel": "sb", "spatial_width": 1.5, "temporal_width": 0, "times": [0.3],
                  "grid": {"r_max": 3, "z_min": 0, "z_max": 8, "spacing": 0.5}},
    "render": {"times": [0.1, 0.3], "width": 160, "height": 120,
               "images": ["particles", "velocity_vectors", "force_network", "weighting_function",
                          "density", "stress_zz", "velocity_field"]}
  })");
  if (!render) j["render"] = {{"times", nlohmann::json::array()}};
  return j;
}

TEST(RunRenders, ARunRendersAtRenderTimesOnItsRenderThread) {
  test::TempDir with("hopper_render_run"), without("hopper_render_run");
  RunOptions o;
  o.threads = 1;
  o.out_dir = with.path().string();
  const RunStatus st = run_scene(parse_scene(small_scene(true), ""), o);
  ASSERT_EQ(st.state, RunState::Finished) << st.error;
  ASSERT_TRUE(st.extra.contains("render"));
  const nlohmann::json& r = st.extra["render"];
  EXPECT_TRUE(r["errors"].empty()) << r.dump();
  EXPECT_TRUE(r["done"].get<bool>());
  EXPECT_EQ(r["images_written"].get<int>(), 2 * 4 + 3);  // 4 snapshot kinds twice, 3 fields once
  const fs::path d = with.path();
  for (const char* f : {"images/particles_0.1.png", "images/force_network_0.1.png",
                        "images/velocity_vectors_0.3.png", "images/weighting_function_0.3.png",
                        "images/density_0.3.png", "images/stress_zz_0.3.png",
                        "images/velocity_field_0.3.png", "particles_0.1.vtu", "particles_0.3.vtu",
                        "contacts_0.1.vtu", "contacts_0.3.vtu", "fields_0.3.vtu", "particles.pvd",
                        "contacts.pvd", "fields.pvd"}) {
    EXPECT_TRUE(fs::exists(d / f)) << f;
  }
  EXPECT_FALSE(fs::exists(d / "images/stress_rr_0.3.png"));  // not asked for
  EXPECT_EQ(read_png((d / "images/particles_0.1.png").string()).width, 160);
  // The snapshots it drew from are stored, with contacts, after the regular ones.
  const std::vector<SnapshotInfo> infos = list_snapshots((d / "snapshots.h5").string());
  int at_render_times = 0;
  for (const SnapshotInfo& i : infos) {
    if (std::abs(i.discharge_time - 0.1) < 1e-6 || std::abs(i.discharge_time - 0.3) < 1e-6) {
      ++at_render_times;
      EXPECT_TRUE(read_snapshot((d / "snapshots.h5").string(), i.key).has_contacts);
    }
  }
  EXPECT_EQ(at_render_times, 2);
  EXPECT_EQ(read_status(d.string()).extra["render"]["images_written"], r["images_written"]);

  // The same run without rendering: the same simulation, row for row.
  o.out_dir = without.path().string();
  const RunStatus plain = run_scene(parse_scene(small_scene(false), ""), o);
  ASSERT_EQ(plain.state, RunState::Finished);
  EXPECT_EQ(text_of(with.path() / "series.csv"), text_of(without.path() / "series.csv"));
  EXPECT_EQ(plain.discharged, st.discharged);
  EXPECT_EQ(plain.step, st.step);
}

TEST(RunRenders, ARenderFailureIsLoggedAndDoesNotFailTheRun) {
  test::TempDir dir("hopper_render_run");
  nlohmann::json j = small_scene(true);
  j["render"]["color_by"] = "no_such_quantity";
  j["render"]["images"] = {"particles"};
  j["render"]["times"] = {0.1};
  RunOptions o;
  o.threads = 1;
  o.out_dir = dir.path().string();
  const RunStatus st = run_scene(parse_scene(j, ""), o);
  EXPECT_EQ(st.state, RunState::Finished);
  const nlohmann::json& errors = st.extra["render"]["errors"];
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].get<std::string>().find("particles at 0.1"), std::string::npos);
  EXPECT_NE(errors[0].get<std::string>().find("color_by"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir.path() / "particles_0.1.vtu"));  // the rest still written
}

}  // namespace
}  // namespace hopper
