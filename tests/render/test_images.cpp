// Every image kind from small synthetic inputs (tests/render/synthetic.hpp): the asked size, not
// blank, coloured where the input puts particles, forces or a field's maximum and not elsewhere
// (world points mapped to pixels through the image's PlotFrame, i.e. the camera set), the same
// pixels from run to run and from another thread.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <thread>

#include "render/images.hpp"
#include "render/run_renders.hpp"
#include "tests/render/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

// A saturated colour (of the colour map or the chart lines): not white, grey or black.
bool coloured(const Rgb& c) {
  const int hi = std::max({c[0], c[1], c[2]}), lo = std::min({c[0], c[1], c[2]});
  return hi - lo > 80;
}
bool white(const Rgb& c) { return c[0] > 245 && c[1] > 245 && c[2] > 245; }
bool reddish(const Rgb& c) { return c[0] > 200 && c[2] < 90; }
bool bluish(const Rgb& c) { return c[2] > 200 && c[0] < 90; }

Rgb at(const Image& img, double x, double z) {
  const std::array<int, 2> p = img.frame.to_pixel(x, z);
  return img.pixel(p[0], p[1]);
}

// Pixels of a world square of half-width h about (x, z) that satisfy `pred`, as a fraction.
template <class Pred>
double share(const Image& img, double x, double z, double h, Pred pred) {
  const auto a = img.frame.to_pixel(x - h, z + h), b = img.frame.to_pixel(x + h, z - h);
  int n = 0, hit = 0;
  for (int r = std::max(0, a[1]); r <= std::min(img.height - 1, b[1]); ++r) {
    for (int c = std::max(0, a[0]); c <= std::min(img.width - 1, b[0]); ++c) {
      ++n;
      hit += pred(img.pixel(c, r)) ? 1 : 0;
    }
  }
  return n ? static_cast<double>(hit) / n : 0;
}

std::size_t distinct_colours(const Image& img) {
  std::set<std::uint32_t> s;
  for (std::size_t k = 0; k + 2 < img.rgb.size(); k += 3) {
    s.insert(static_cast<std::uint32_t>(img.rgb[k]) << 16 | img.rgb[k + 1] << 8 | img.rgb[k + 2]);
  }
  return s.size();
}

double non_white_share(const Image& img) {
  std::size_t n = 0;
  for (std::size_t k = 0; k + 2 < img.rgb.size(); k += 3) {
    n += white({img.rgb[k], img.rgb[k + 1], img.rgb[k + 2]}) ? 0 : 1;
  }
  return static_cast<double>(n) / (static_cast<double>(img.rgb.size()) / 3);
}

Image draw(const std::string& kind, const ImageOptions& o) {
  if (kind == "particles") return render_particles(test::synthetic_snapshot(), o);
  if (kind == "velocity_vectors") return render_velocity_vectors(test::synthetic_snapshot(), o);
  if (kind == "force_network") return render_force_network(test::synthetic_snapshot(), o);
  if (kind == "weighting_function") {
    WeightingInput in;
    in.spatial_width = 3;
    in.temporal_width = 2;
    in.discharge_time = 10;
    return render_weighting_function(in, o);
  }
  return render_field(test::synthetic_frame(), kind, o);
}

TEST(RenderImages, EveryKindHasTheAskedSizeAndIsNotBlank) {
  for (const std::string& kind : image_kinds()) {
    SCOPED_TRACE(kind);
    const Image img = draw(kind, test::small_options(200, 150));
    ASSERT_EQ(img.width, 200);
    ASSERT_EQ(img.height, 150);
    ASSERT_EQ(img.rgb.size(), 200u * 150u * 3u);
    // Text, axes, outline and data: more than 3% of the pixels, and a colour bar's worth of
    // colours (charts: the lines and anti-aliased text).
    EXPECT_GT(non_white_share(img), 0.03);
    EXPECT_GT(distinct_colours(img), 20u);
  }
}

TEST(RenderImages, PngHasTheAskedSize) {
  test::TempDir dir("hopper_render_png");
  const std::string path = (dir.path() / "images" / "p.png").string();
  const Image img = draw("particles", test::small_options(333, 217));
  write_png(img, path);
  const Image back = read_png(path);
  EXPECT_EQ(back.width, 333);
  EXPECT_EQ(back.height, 217);
  EXPECT_EQ(back.rgb, img.rgb);  // PNG is lossless
  // No temporary file left beside it.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path() / "images")) ++files;
  EXPECT_EQ(files, 1u);
}

TEST(RenderImages, ParticlesAreDrawnWhereTheSectionIsAndColouredBySpeed) {
  const Image img = draw("particles", test::small_options(400, 300));
  // The section block (centres x in [-4, -2], z in [1, 3]) is coloured; the off-section block
  // (x in [2, 4], |y| = 2) and the gap between them are not.
  EXPECT_GT(share(img, -3, 2, 1.2, coloured), 0.6);
  EXPECT_EQ(share(img, 3, 2, 1.2, coloured), 0.0);
  EXPECT_EQ(share(img, 0, 2, 0.6, coloured), 0.0);
  // Speed: the top right particle is the fastest (red), the bottom left one has half of its
  // speed (green, mid-scale), the colour bar runs from 0.
  EXPECT_TRUE(reddish(at(img, -2, 3)));
  const Rgb slow = at(img, -4, 1);
  EXPECT_GT(slow[1], 200);
  EXPECT_LT(slow[0], 150);
  EXPECT_LT(slow[2], 150);
}

TEST(RenderImages, ColourByChoosesTheQuantity) {
  ImageOptions o = test::small_options(400, 300);
  o.color_by = "height";
  const Image img = draw("particles", o);
  // z from 1 (blue) to 3 (red), whatever the speed.
  EXPECT_TRUE(bluish(at(img, -2, 1)));
  EXPECT_TRUE(reddish(at(img, -4, 3)));
  o.color_by = "no_such_quantity";
  EXPECT_THROW(draw("particles", o), RenderInputError);
}

TEST(RenderImages, VelocityArrowsStartAtTheSectionParticles) {
  const Image img = draw("velocity_vectors", test::small_options(400, 300));
  // Arrows point down from each centre: the fastest (v_z = -2, at (-2, 3)) 1.5 d long, so the
  // point 0.5 d below its centre lies on its shaft; nothing off the section or in the gap.
  EXPECT_TRUE(coloured(at(img, -2, 2.5)));
  EXPECT_GT(share(img, -3, 2, 1.3, coloured), 0.03);
  EXPECT_EQ(share(img, 3, 2, 1.2, coloured), 0.0);
  EXPECT_EQ(share(img, 0, 2.5, 0.5, coloured), 0.0);
}

TEST(RenderImages, ForceNetworkSticksJoinContactingSectionParticles) {
  const Image img = draw("force_network", test::small_options(400, 300));
  // The wall contact of (-4, 1) is a stick down to the bottom; the largest force (8, between
  // (-2, 2) and (-2, 3)) is red, a small one (1, between (-4, 1) and (-4, 2)) blue. The
  // off-section contacts are not drawn.
  EXPECT_TRUE(coloured(at(img, -4, 0.5)));
  EXPECT_TRUE(reddish(at(img, -2, 2.5)));
  EXPECT_TRUE(bluish(at(img, -4, 1.5)));
  EXPECT_TRUE(coloured(at(img, -3.5, 2)));  // (-4, 2)-(-3, 2)
  EXPECT_EQ(share(img, 3, 2, 1.2, coloured), 0.0);
  EXPECT_EQ(share(img, 0, 2, 0.6, coloured), 0.0);
  // Between sticks, inside a cell of the block, no colour (only the faint discs).
  EXPECT_FALSE(coloured(at(img, -3.5, 1.5)));
  Snapshot none = test::synthetic_snapshot();
  none.has_contacts = false;
  none.contacts.clear();
  EXPECT_THROW(render_force_network(none, test::small_options()), RenderInputError);
}

TEST(RenderImages, WeightingFunctionChartsHaveLinesInBothHalves) {
  const Image img = draw("weighting_function", test::small_options(400, 300));
  int left = 0, right = 0;
  for (int r = 40; r < img.height; ++r) {
    for (int c = 0; c < img.width; ++c) {
      if (coloured(img.pixel(c, r))) (c < img.width / 2 ? left : right) += 1;
    }
  }
  EXPECT_GT(left, 100);
  EXPECT_GT(right, 100);
}

TEST(RenderImages, FieldMapsAreMirroredAndPeakWhereTheFieldDoes) {
  const ImageOptions o = test::small_options(400, 300);
  const Image density = draw("density", o);
  // The bump at r = 4, z = 8, on both sides of the axis; the rest is low (blue).
  EXPECT_TRUE(reddish(at(density, 4, 8)));
  EXPECT_TRUE(reddish(at(density, -4, 8)));
  EXPECT_TRUE(bluish(at(density, 0, 2)));
  EXPECT_TRUE(bluish(at(density, 1.5, 8)));
  // Each tensor component from its own place (component indices of fields.hpp).
  const Image zz = draw("stress_zz", o);
  EXPECT_TRUE(reddish(at(zz, 2.2, 9.8)));
  EXPECT_TRUE(bluish(at(zz, 2.2, 0.2)));
  const Image rr = draw("stress_rr", o);
  EXPECT_TRUE(reddish(at(rr, 0.1, 5.2)));
  EXPECT_TRUE(bluish(at(rr, -4.9, 5.2)));
  EXPECT_TRUE(bluish(at(rr, 4.9, 5.2)));
  const Image rz = draw("stress_rz", o);
  EXPECT_TRUE(reddish(at(rz, -4.9, 5.2)));
  EXPECT_TRUE(bluish(at(rz, 0.1, 5.2)));
  const Image mrt = draw("couple_stress_rtheta", o);
  EXPECT_TRUE(reddish(at(mrt, 4.9, 5.2)));
  EXPECT_TRUE(bluish(at(mrt, 0.1, 5.2)));
  const Image mzt = draw("couple_stress_ztheta", o);
  EXPECT_TRUE(reddish(at(mzt, 2.2, 0.2)));
  EXPECT_TRUE(bluish(at(mzt, 2.2, 9.8)));
  // Speed under the arrows: 0 at the bottom of the axis.
  const Image v = draw("velocity_field", o);
  EXPECT_TRUE(bluish(at(v, 0.3, 0.1)));
}

TEST(RenderImages, FieldMissingFromTheFrameIsAnInputError) {
  FieldFrame f = test::synthetic_frame();
  f.stress.clear();
  EXPECT_THROW(render_field(f, "stress_zz", test::small_options()), RenderInputError);
  EXPECT_THROW(render_field(f, "particles", test::small_options()), RenderInputError);
  EXPECT_NO_THROW(render_field(f, "density", test::small_options()));
}

TEST(RenderImages, SameInputSamePixels) {
  for (const std::string kind : {"particles", "force_network", "stress_rz", "weighting_function"}) {
    SCOPED_TRACE(kind);
    const Image a = draw(kind, test::small_options(200, 150));
    const Image b = draw(kind, test::small_options(200, 150));
    EXPECT_EQ(a.rgb, b.rgb);
  }
}

TEST(RenderImages, WorkerThreadsRenderTheSamePixels) {
  const Image here = draw("particles", test::small_options(200, 150));
  const Image chart_here = draw("weighting_function", test::small_options(200, 150));
  // Two threads at once, each with its own context, twice each.
  Image a, b, c;
  std::thread t1([&] {
    a = draw("particles", test::small_options(200, 150));
    c = draw("particles", test::small_options(200, 150));
  });
  std::thread t2([&] { b = draw("weighting_function", test::small_options(200, 150)); });
  t1.join();
  t2.join();
  EXPECT_EQ(a.rgb, here.rgb);
  EXPECT_EQ(c.rgb, here.rgb);
  EXPECT_EQ(b.rgb, chart_here.rgb);
}

}  // namespace
}  // namespace hopper
