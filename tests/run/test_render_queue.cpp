// run/render_queue.*, the run's render thread: a snapshot job draws the particle kinds asked for
// (and weighting_function) and writes particles_T.vtu and contacts_T.vtu with their .pvd; a
// fields job draws the field kinds and fields_T.vtu; a failed image is listed in the status and
// the rest still drawn; push waits while the queue is full and nothing is dropped; finish
// drains the queue and may be called twice.
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>

#include "render/run_renders.hpp"
#include "run/render_queue.hpp"
#include "tests/render/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;

RenderSettings settings(std::vector<std::string> images, std::string color_by = "speed") {
  RenderSettings s;
  s.times = {10};
  s.images = std::move(images);
  s.image = test::small_options(120, 90);
  s.image.color_by = std::move(color_by);
  return s;
}

TEST(RenderQueue, DrawsWhatIsAskedAndWritesTheVtkFiles) {
  test::TempDir dir("hopper_render_queue");
  const fs::path d = dir.path();
  RenderQueue q(d.string(),
                settings({"particles", "force_network", "weighting_function", "density", "stress_zz"}));
  auto snap = std::make_shared<const Snapshot>(test::synthetic_snapshot());
  FieldFrame f = test::synthetic_frame();
  f.discharge_time = snap->discharge_time;
  q.push_snapshot(snap);
  q.push_fields(std::make_shared<const FieldFrame>(f));
  q.finish();
  q.finish();  // idempotent
  const RenderQueueStatus st = q.status();
  EXPECT_TRUE(st.errors.empty()) << st.errors.front();
  EXPECT_TRUE(st.done);
  EXPECT_EQ(st.queued, 0u);
  const std::string t = time_label(snap->discharge_time);
  for (const char* kind : {"particles", "force_network", "weighting_function", "density", "stress_zz"}) {
    EXPECT_TRUE(fs::exists(d / "images" / (std::string(kind) + "_" + t + ".png"))) << kind;
  }
  EXPECT_FALSE(fs::exists(d / "images" / ("velocity_vectors_" + t + ".png"))) << "not asked for";
  EXPECT_EQ(st.images_written, 5);
  for (const char* what : {"particles", "contacts", "fields"}) {
    EXPECT_TRUE(fs::exists(d / (std::string(what) + "_" + t + ".vtu"))) << what;
    EXPECT_TRUE(fs::exists(d / (std::string(what) + ".pvd"))) << what;
  }
  EXPECT_EQ(st.files_written, 3);
}

TEST(RenderQueue, AFailedImageIsListedAndTheRestDrawn) {
  test::TempDir dir("hopper_render_queue");
  RenderQueue q(dir.path().string(), settings({"particles", "velocity_vectors"}, "no_such_quantity"));
  q.push_snapshot(std::make_shared<const Snapshot>(test::synthetic_snapshot()));
  q.finish();
  const RenderQueueStatus st = q.status();
  ASSERT_EQ(st.errors.size(), 1u);
  EXPECT_NE(st.errors[0].find("particles at"), std::string::npos) << st.errors[0];
  EXPECT_NE(st.errors[0].find("color_by"), std::string::npos) << st.errors[0];
  EXPECT_EQ(st.images_written, 1);  // velocity_vectors
}

TEST(RenderQueue, PushWaitsWhileFullAndDropsNothing) {
  test::TempDir dir("hopper_render_queue");
  RenderQueue q(dir.path().string(), settings({"particles"}), 1);
  auto base = test::synthetic_snapshot();
  for (int k = 0; k < 4; ++k) {
    Snapshot s = base;
    s.discharge_time = 10 + k;
    q.push_snapshot(std::make_shared<const Snapshot>(std::move(s)));
    EXPECT_LE(q.status().queued, 2u) << "one waiting, one being drawn at most";
  }
  q.finish();
  const RenderQueueStatus st = q.status();
  EXPECT_EQ(st.images_written, 4);
  EXPECT_GT(st.wait_seconds, 0.0) << "a queue of one makes the pusher wait";
  for (int k = 0; k < 4; ++k) {
    EXPECT_TRUE(fs::exists(dir.path() / "images" / ("particles_" + time_label(10 + k) + ".png")));
  }
}

}  // namespace
}  // namespace hopper
