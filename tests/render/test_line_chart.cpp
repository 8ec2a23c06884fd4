// render_line_chart (render/images.hpp) and `hopper chart`'s spec (app/chart.hpp): panels side
// by side with each series in its palette colour, points that are not finite left out, bad
// input refused naming what is wrong, and the PNG written at the asked size.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <limits>

#include "app/chart.hpp"
#include "render/images.hpp"
#include "render/run_renders.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

// The first two palette colours (render/chart_images.cpp): blue, orange.
bool near(const std::array<std::uint8_t, 3>& c, int r, int g, int b) {
  return std::abs(c[0] - r) < 40 && std::abs(c[1] - g) < 40 && std::abs(c[2] - b) < 40;
}
constexpr int kBlue[3] = {31, 119, 180}, kOrange[3] = {255, 127, 14};

// Pixels of colour `rgb` in columns [c0, c1) below the title.
int count(const Image& img, int c0, int c1, const int rgb[3]) {
  int n = 0;
  for (int r = img.height / 8; r < img.height; ++r) {
    for (int c = c0; c < c1; ++c) n += near(img.pixel(c, r), rgb[0], rgb[1], rgb[2]) ? 1 : 0;
  }
  return n;
}

LineSeries line(const std::string& name, double slope) {
  LineSeries s{name, {}, {}};
  for (int k = 0; k <= 50; ++k) {
    s.x.push_back(k);
    s.y.push_back(slope * k);
  }
  return s;
}

ImageOptions size(int w, int h) {
  ImageOptions o;
  o.width = w;
  o.height = h;
  return o;
}

TEST(LineChart, EachPanelDrawsItsOwnSeriesInPaletteColours) {
  LineChartInput in;
  in.title = "two panels";
  in.panels.push_back({"(a)", "t", "v", {line("one", 1)}, 0, 0});
  in.panels.push_back({"(b)", "r", "v", {line("one", -1), line("two", 2)}, 0, 0});
  const Image img = render_line_chart(in, size(600, 300));
  ASSERT_EQ(img.width, 600);
  ASSERT_EQ(img.height, 300);
  // Blue in both halves (each panel's first series); orange only in the right one.
  EXPECT_GT(count(img, 0, 300, kBlue), 40);
  EXPECT_GT(count(img, 300, 600, kBlue), 40);
  EXPECT_GT(count(img, 300, 600, kOrange), 40);
  EXPECT_LT(count(img, 0, 300, kOrange), 5);
}

TEST(LineChart, NonFinitePointsAreLeftOutAndBadInputIsRefused) {
  LineChartInput in;
  in.title = "gaps";
  LineSeries s = line("with gaps", 1);
  s.y[10] = std::numeric_limits<double>::quiet_NaN();
  s.x[20] = INFINITY;
  in.panels.push_back({"(a)", "x", "y", {s}, 0, 0});
  EXPECT_NO_THROW(render_line_chart(in, size(200, 150)));

  LineChartInput none;
  EXPECT_THROW(render_line_chart(none, size(200, 150)), RenderInputError);
  LineChartInput uneven = in;
  uneven.panels[0].series[0].y.pop_back();
  EXPECT_THROW(render_line_chart(uneven, size(200, 150)), RenderInputError);
  LineChartInput empty = in;
  empty.panels[0].series[0].y.assign(empty.panels[0].series[0].y.size(), NAN);
  EXPECT_THROW(render_line_chart(empty, size(200, 150)), RenderInputError);
}

TEST(ChartSpec, ReadsPanelsSeriesAndNullsAndNamesWhatIsWrong) {
  const nlohmann::json spec = nlohmann::json::parse(R"j({
    "title": "Fig. 5",
    "panels": [{"title": "(a)", "x_title": "t", "y_title": "v_z", "x_range": [0, 10],
                "series": [{"name": "L_t = 1", "x": [0, 1, 2], "y": [0.5, null, 1.5]}]},
               {"series": [{"x": [1], "y": [2]}]}]})j");
  const LineChartInput in = line_chart_from_json(spec);
  EXPECT_EQ(in.title, "Fig. 5");
  ASSERT_EQ(in.panels.size(), 2u);
  EXPECT_EQ(in.panels[0].y_title, "v_z");
  EXPECT_EQ(in.panels[0].x_min, 0);
  EXPECT_EQ(in.panels[0].x_max, 10);
  ASSERT_EQ(in.panels[0].series.size(), 1u);
  EXPECT_EQ(in.panels[0].series[0].name, "L_t = 1");
  EXPECT_TRUE(std::isnan(in.panels[0].series[0].y[1]));
  EXPECT_EQ(in.panels[1].series[0].y[0], 2);

  const auto refused = [](const char* text, const std::string& path) {
    try {
      line_chart_from_json(nlohmann::json::parse(text));
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << text << " was accepted";
  };
  refused(R"j({"title": "x"})j", "panels");
  refused(R"j({"panels": []})j", "panels");
  refused(R"j({"panels": [{"series": [{"x": [1, 2], "y": [1]}]}]})j", "panels.0.series.0");
  refused(R"j({"panels": [{}, {"series": [{"x": [1], "y": ["a"]}]}]})j", "panels.0.series");
  refused(R"j({"panels": [{"series": [{"x": [1], "y": ["a"]}]}]})j", "panels.0.series.0.y.0");
  refused(R"j({"panels": [{"x_range": [2, 1], "series": []}]})j", "panels.0.x_range");
}

TEST(ChartSpec, DrawChartFileWritesThePngAtTheAskedSize) {
  test::TempDir dir("hopper_chart_file");
  const std::string spec = (dir.path() / "c.json").string();
  std::ofstream(spec) << R"j({"title": "t", "panels": [{"series": [{"name": "a", "x": [0, 1, 2],
                            "y": [0, 1, 4]}]}]})j";
  const std::string png = (dir.path() / "c.png").string();
  draw_chart_file(spec, png, 320, 200);
  const Image img = read_png(png);
  EXPECT_EQ(img.width, 320);
  EXPECT_EQ(img.height, 200);
  EXPECT_GT(count(img, 0, 320, kBlue), 20);
  std::ofstream(spec) << "{not json";
  EXPECT_THROW(draw_chart_file(spec, png, 320, 200), std::invalid_argument);
  std::ofstream(spec) << R"j({"panels": [{"series": [{"x": [0], "y": [null]}]}]})j";
  EXPECT_THROW(draw_chart_file(spec, png, 320, 200), std::invalid_argument);
  EXPECT_THROW(draw_chart_file((dir.path() / "none.json").string(), png, 320, 200),
               std::runtime_error);
}

}  // namespace
}  // namespace hopper
