// pareto.png of `hopper sweep` (render_pareto): the asked size, not blank, each point drawn in
// its series' colour where the axes put it (log axes when the values span decades), the
// reference row as a line and not as a point, and the same pixels twice.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

#include "render/images.hpp"

namespace hopper {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

int colour_distance(const Rgb& a, const std::array<unsigned char, 3>& b) {
  return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]);
}

// The share of the pixels in a (2h+1)^2 square about (column, row) within `tol` of colour c.
double share_near(const Image& img, std::array<int, 2> p, int h,
                  const std::array<unsigned char, 3>& c, int tol = 60) {
  int n = 0, hit = 0;
  for (int r = p[1] - h; r <= p[1] + h; ++r)
    for (int col = p[0] - h; col <= p[0] + h; ++col) {
      if (r < 0 || col < 0 || r >= img.height || col >= img.width) continue;
      ++n;
      hit += colour_distance(img.pixel(col, r), c) <= tol ? 1 : 0;
    }
  return n ? static_cast<double>(hit) / n : 0.0;
}

ParetoInput sample_input() {
  ParetoInput in;
  in.title = "sweep of time_step";
  // Four rows: the first is the reference (errors 0), costs over two decades.
  in.cost = {40.0, 20.0, 10.0, 0.5};
  in.labels = {"time_step=0.00025", "time_step=0.0005", "time_step=0.001", "time_step=0.02"};
  in.reference = 0;
  in.series = {{"discharge_rate_error", {0.0, 0.002, 0.01, 0.3}},
               {"packing_fraction_error", {0.0, 0.0005, NAN, 0.05}}};
  return in;
}

TEST(RenderPareto, HasTheAskedSizeAndIsNotBlank) {
  ParetoLayout layout;
  const Image img = render_pareto(sample_input(), ImageOptions{640, 480, "speed", {}}, &layout);
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 480);
  ASSERT_EQ(img.rgb.size(), 640u * 480u * 3u);
  std::size_t non_white = 0;
  for (std::size_t k = 0; k + 2 < img.rgb.size(); k += 3) {
    non_white += (img.rgb[k] < 240 || img.rgb[k + 1] < 240 || img.rgb[k + 2] < 240) ? 1 : 0;
  }
  // Axes, their labels, the title, legend, points and the row labels: more than 2 %.
  EXPECT_GT(static_cast<double>(non_white) / (640.0 * 480.0), 0.02);
}

TEST(RenderPareto, PointsAreWhereTheLogAxesPutThemInTheirSeriesColour) {
  const ParetoInput in = sample_input();
  ParetoLayout layout;
  const Image img = render_pareto(in, ImageOptions{800, 600, "speed", {}}, &layout);
  ASSERT_TRUE(layout.log_x);  // costs 0.5..20 (the reference's 40 is a line)
  ASSERT_TRUE(layout.log_y);  // errors 5e-4..0.3
  ASSERT_EQ(layout.points.size(), 2u);
  // The reference row (errors 0) and the NaN are not drawn as points.
  EXPECT_EQ(layout.points[0][0][0], -1);
  EXPECT_EQ(layout.points[1][0][0], -1);
  EXPECT_EQ(layout.points[1][2][0], -1);
  for (std::size_t s = 0; s < 2; ++s) {
    for (std::size_t r = 1; r < 4; ++r) {
      const auto p = layout.points[s][r];
      if (p[0] < 0) continue;
      SCOPED_TRACE("series " + std::to_string(s) + " row " + std::to_string(r));
      ASSERT_GE(p[0], 0);
      ASSERT_LT(p[0], img.width);
      ASSERT_GE(p[1], 0);
      ASSERT_LT(p[1], img.height);
      // The marker's centre: most of a 3 x 3 square in the series' colour.
      EXPECT_GE(share_near(img, p, 1, layout.colour(s)), 0.5);
    }
  }
  // Cheaper is further left, larger error higher (smaller row index), on both series.
  const auto& d = layout.points[0];
  EXPECT_LT(d[3][0], d[2][0]);
  EXPECT_LT(d[2][0], d[1][0]);
  EXPECT_LT(d[3][1], d[2][1]);
  EXPECT_LT(d[2][1], d[1][1]);
  // Logarithmic: cost 10 lies between 0.5 and 20 at log(10/0.5)/log(20/0.5) of the way
  // (within 2 pixels), and error 0.01 between 0.002 and 0.3 likewise.
  const double fx = std::log(10.0 / 0.5) / std::log(20.0 / 0.5);
  EXPECT_NEAR(d[2][0], d[3][0] + fx * (d[1][0] - d[3][0]), 2.0);
  const double fy = std::log(0.01 / 0.002) / std::log(0.3 / 0.002);
  EXPECT_NEAR(d[2][1], d[1][1] + fy * (d[3][1] - d[1][1]), 2.0);
  // The same cost gives the same column in both series.
  EXPECT_NEAR(layout.points[1][1][0], d[1][0], 1.0);
  // The reference's dashed line: grey pixels in the column of its cost somewhere along the
  // plot's height, and far from the points no series colour.
  EXPECT_LT(
      share_near(img, {(d[3][0] + d[2][0]) / 2, (d[3][1] + d[1][1]) / 2}, 3, layout.colour(0), 30),
      0.01);
}

TEST(RenderPareto, ASeriesNotRelativeToTheReferenceIsDrawnOnItToo) {
  ParetoInput in = sample_input();
  // An error against a closed form: the reference row has one as every other row.
  in.series.push_back({"contact_time_vs_closed_form", {1e-4, 3e-4, 1e-3, 0.02}, false});
  ParetoLayout layout;
  const Image img = render_pareto(in, ImageOptions{800, 600, "speed", {}}, &layout);
  ASSERT_EQ(layout.points.size(), 3u);
  EXPECT_EQ(layout.points[0][0][0], -1);  // relative to the reference: not on it
  const auto p = layout.points[2][0];
  ASSERT_GE(p[0], 0);
  EXPECT_GE(share_near(img, p, 1, layout.colour(2)), 0.5);
  // On the reference's cost: right of every other row.
  EXPECT_GT(p[0], layout.points[2][1][0]);
}

TEST(RenderPareto, LinearAxesWhenTheValuesSpanLittle) {
  ParetoInput in;
  in.title = "threads";
  in.cost = {30.0, 20.0};
  in.labels = {"threads=1", "threads=2"};
  in.reference = 0;
  in.series = {{"discharge_rate_error", {0.0, 0.01}}};
  ParetoLayout layout;
  const Image img = render_pareto(in, ImageOptions{400, 300, "speed", {}}, &layout);
  EXPECT_FALSE(layout.log_x);
  EXPECT_FALSE(layout.log_y);
  ASSERT_GE(layout.points[0][1][0], 0);
  EXPECT_GE(share_near(img, layout.points[0][1], 1, layout.colour(0)), 0.5);
}

TEST(RenderPareto, SamePixelsTwice) {
  const Image a = render_pareto(sample_input(), ImageOptions{320, 240, "speed", {}});
  const Image b = render_pareto(sample_input(), ImageOptions{320, 240, "speed", {}});
  EXPECT_EQ(a.rgb, b.rgb);
}

}  // namespace
}  // namespace hopper
