// Line charts of panels side by side (render_line_chart: Figs. 4-6 of docs/paper.md), of which
// weighting_function (Fig. 4) is one: the temporal f(s) and spatial g(s) kernels for several
// widths; and `hopper sweep`'s pareto.png, error against cost (a vtkChartXY of points, with a
// context item of its own for the point labels).
#include <vtkAxis.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContext2D.h>
#include <vtkContextActor.h>
#include <vtkContextItem.h>
#include <vtkContextScene.h>
#include <vtkDoubleArray.h>
#include <vtkObjectFactory.h>
#include <vtkPen.h>
#include <vtkPlot.h>
#include <vtkPlotPoints.h>
#include <vtkRenderer.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include "render/frame_common.hpp"
#include "render/images.hpp"
#include "render/run_renders.hpp"

namespace hopper {

namespace {

// Line colours, one per width, in order.
constexpr unsigned char kPalette[][3] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                         {214, 39, 40},  {148, 103, 189}, {140, 86, 75},
                                         {227, 119, 194}, {23, 190, 207}, {188, 189, 34}};
constexpr std::size_t kColours = sizeof kPalette / sizeof kPalette[0];

std::string width_name(const char* symbol, double w) {
  char text[48];
  std::snprintf(text, sizeof text, "%s = %g", symbol, w);
  return text;
}

// A chart with its title and legend in the house style (line charts and pareto.png).
vtkSmartPointer<vtkChartXY> new_chart(const std::string& title, int font) {
  auto chart = vtkSmartPointer<vtkChartXY>::New();
  chart->SetTitle(title);
  chart->GetTitleProperties()->SetFontSize(font + 2);
  chart->GetTitleProperties()->SetColor(0, 0, 0);
  chart->SetShowLegend(true);
  chart->GetLegend()->GetLabelProperties()->SetFontSize(font);
  return chart;
}

void style_axes(vtkChartXY* chart, const std::string& x_title, const std::string& y_title,
                int font) {
  for (const int a : {vtkAxis::BOTTOM, vtkAxis::LEFT}) {
    vtkAxis* axis = chart->GetAxis(a);
    axis->SetTitle(a == vtkAxis::BOTTOM ? x_title : y_title);
    axis->GetTitleProperties()->SetFontSize(font);
    axis->GetTitleProperties()->SetColor(0, 0, 0);
    axis->GetLabelProperties()->SetFontSize(font - 1);
    axis->GetLabelProperties()->SetColor(0, 0, 0);
  }
}

// One panel: a table of two columns (x, y) per series, since series need not share their x.
vtkSmartPointer<vtkChartXY> line_panel(const LinePanel& p, int font) {
  vtkSmartPointer<vtkChartXY> chart = new_chart(p.title, font);
  std::size_t points = 0;
  for (std::size_t k = 0; k < p.series.size(); ++k) {
    const LineSeries& s = p.series[k];
    if (s.x.size() != s.y.size()) {
      throw RenderInputError("line chart \"" + p.title + "\": series \"" + s.name + "\" has " +
                             std::to_string(s.x.size()) + " x and " + std::to_string(s.y.size()) +
                             " y values");
    }
    auto table = vtkSmartPointer<vtkTable>::New();
    auto x = vtkSmartPointer<vtkDoubleArray>::New();
    x->SetName("x");
    auto y = vtkSmartPointer<vtkDoubleArray>::New();
    y->SetName(s.name.c_str());
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x->InsertNextValue(s.x[i]);
      y->InsertNextValue(s.y[i]);
    }
    if (x->GetNumberOfValues() == 0) continue;
    points += static_cast<std::size_t>(x->GetNumberOfValues());
    table->AddColumn(x);
    table->AddColumn(y);
    vtkPlot* line = chart->AddPlot(vtkChart::LINE);
    line->SetInputData(table, 0, 1);
    const unsigned char* c = kPalette[k % kColours];
    line->SetColor(c[0], c[1], c[2], 255);
    line->SetWidth(2.0);
  }
  if (points == 0) throw RenderInputError("line chart \"" + p.title + "\": no finite point");
  style_axes(chart, p.x_title, p.y_title, font);
  if (p.x_min < p.x_max) {
    chart->GetAxis(vtkAxis::BOTTOM)->SetBehavior(vtkAxis::FIXED);
    chart->GetAxis(vtkAxis::BOTTOM)->SetRange(p.x_min, p.x_max);
  }
  return chart;
}

// The samples of one kernel for several widths: a series per width over [s_min, s_max].
LinePanel kernel_panel(std::string title, std::string x_title, std::string y_title,
                       const char* symbol, const std::vector<double>& widths, double s_min,
                       double s_max, const std::function<double(double, double)>& value) {
  constexpr int kSamples = 401;
  LinePanel p{std::move(title), std::move(x_title), std::move(y_title), {}, s_min, s_max};
  for (const double w : widths) {
    LineSeries s{width_name(symbol, w), {}, {}};
    for (int k = 0; k < kSamples; ++k) {
      s.x.push_back(s_min + (s_max - s_min) * k / (kSamples - 1));
      s.y.push_back(value(w, s.x.back()));
    }
    p.series.push_back(std::move(s));
  }
  return p;
}

}  // namespace

Image render_line_chart(const LineChartInput& in, const ImageOptions& opt) {
  if (in.panels.empty()) throw RenderInputError("line chart \"" + in.title + "\": no panel");
  Canvas c(opt.width, opt.height);
  const int font = c.font_size(0.026);
  std::vector<vtkSmartPointer<vtkChartXY>> charts;
  for (const LinePanel& p : in.panels) charts.push_back(line_panel(p, font));

  // Side by side below the title, each 0.98 / n of the width less a gap.
  const float W = static_cast<float>(opt.width), H = static_cast<float>(opt.height);
  const float n = static_cast<float>(charts.size());
  const float cell = 0.98f / n;
  auto scene = vtkSmartPointer<vtkContextScene>::New();
  for (std::size_t k = 0; k < charts.size(); ++k) {
    charts[k]->SetAutoSize(false);
    charts[k]->SetSize(vtkRectf((0.01f + cell * static_cast<float>(k)) * W, 0.01f * H,
                                (cell - 0.02f) * W, 0.87f * H));
    scene->AddItem(charts[k]);
  }
  auto actor = vtkSmartPointer<vtkContextActor>::New();
  actor->SetScene(scene);
  c.renderer()->AddActor(actor);
  scene->SetRenderer(c.renderer());
  c.add_title(in.title);
  return c.render();
}

Image render_weighting_function(const WeightingInput& in, const ImageOptions& opt) {
  // Widths of the paper's Fig. 4 and the scene's own.
  const auto widths_with = [](double own) {
    std::vector<double> w = {1, 2, 4, 6};
    if (own > 0 && std::none_of(w.begin(), w.end(), [&](double x) { return std::abs(x - own) < 1e-9; })) {
      w.push_back(own);
    }
    std::sort(w.begin(), w.end());
    return w;
  };
  const std::vector<double> lt = widths_with(in.temporal_width);
  const std::vector<double> lp = widths_with(in.spatial_width);
  const double t_support = TemporalKernel(in.kernel, lt.back()).support();
  const double s_support = SpatialKernel(in.kernel, lp.back()).support();
  const std::string kernel = kernel_name(in.kernel);
  LineChartInput chart;
  chart.title = "weighting_function (" + kernel + " kernel)  " + discharge_time_text(in.discharge_time);
  chart.panels.push_back(kernel_panel(
      "(a) f(s), eq. 24, kernel " + kernel, "s [sqrt(d/g)]", "f(s) [1/sqrt(d/g)]", "L_t", lt,
      -1.02 * t_support, 1.02 * t_support,
      [&](double w, double s) { return TemporalKernel(in.kernel, w)(s); }));
  chart.panels.push_back(kernel_panel(
      "(b) g(s), eq. 25, kernel " + kernel, "s [d]", "g(s) [1/d^3]", "L_p", lp, 0,
      1.02 * s_support, [&](double w, double s) { return SpatialKernel(in.kernel, w)(s); }));
  return render_line_chart(chart, opt);
}

// ---- pareto.png ------------------------------------------------------------------------------

namespace {

// A data point to scene coordinates (pixels from the bottom left) through the chart's axes as
// laid out by its last Paint: each axis runs from Point1 to Point2 over [Minimum, Maximum],
// which are log10 values on a log axis.
std::array<float, 2> to_scene(vtkChartXY* chart, double x, double y) {
  const auto map = [](vtkAxis* a, double v, int component) {
    const double s = a->GetLogScaleActive() ? std::log10(v) : v;
    const float* p1 = a->GetPoint1();
    const float* p2 = a->GetPoint2();
    const double lo = a->GetMinimum(), hi = a->GetMaximum();
    return static_cast<float>(p1[component] + (s - lo) / (hi - lo) * (p2[component] - p1[component]));
  };
  return {map(chart->GetAxis(vtkAxis::BOTTOM), x, 0), map(chart->GetAxis(vtkAxis::LEFT), y, 1)};
}

// The row labels, drawn after the chart (the scene paints its items in order, so the axes
// are laid out by then) beside each row's highest point.
class PointLabels : public vtkContextItem {
 public:
  static PointLabels* New();
  vtkTypeMacro(PointLabels, vtkContextItem)

  struct Label {
    double x = 0, y = 0;
    std::string text;
  };
  vtkChartXY* chart = nullptr;
  std::vector<Label> labels;
  int font = 12;

  bool Paint(vtkContext2D* painter) override {
    vtkTextProperty* t = painter->GetTextProp();
    t->SetFontSize(font);
    t->SetColor(0.15, 0.15, 0.15);
    t->SetJustificationToLeft();
    t->SetVerticalJustificationToBottom();
    t->SetBold(false);
    t->SetItalic(false);
    t->SetFontFamilyToArial();
    const float right = chart->GetAxis(vtkAxis::BOTTOM)->GetPoint2()[0];
    const float f = static_cast<float>(font);
    for (const Label& l : labels) {
      const std::array<float, 2> p = to_scene(chart, l.x, l.y);
      // Labels that would run past the plot's right end are drawn to the left of the point.
      const bool flip = p[0] + 0.6f * f * static_cast<float>(l.text.size()) > right;
      if (flip) {
        t->SetJustificationToRight();
      } else {
        t->SetJustificationToLeft();
      }
      painter->ApplyTextProp(t);
      painter->DrawString(flip ? p[0] - 0.6f * f : p[0] + 0.6f * f, p[1] + 0.3f * f, l.text);
    }
    return true;
  }
};
vtkStandardNewMacro(PointLabels);

bool drawable(double v) { return std::isfinite(v); }

}  // namespace

std::array<unsigned char, 3> ParetoLayout::colour(std::size_t series) const {
  const unsigned char* c = kPalette[series % kColours];
  return {c[0], c[1], c[2]};
}

Image render_pareto(const ParetoInput& in, const ImageOptions& opt, ParetoLayout* layout) {
  const std::size_t rows = in.cost.size();
  // The reference row's point of a series relative to it (0 by definition) is not drawn.
  const auto skipped = [&](const ParetoSeries& s, std::size_t r) {
    return s.relative_to_reference && static_cast<int>(r) == in.reference;
  };
  const auto has_cost = [&](std::size_t r) { return r < rows && drawable(in.cost[r]) && in.cost[r] > 0; };
  // The axes: logarithmic where the values span enough and are all > 0.
  double c_lo = INFINITY, c_hi = -INFINITY, e_lo = INFINITY, e_hi = -INFINITY, e_min_all = INFINITY;
  for (std::size_t r = 0; r < rows; ++r) {
    if (!has_cost(r)) continue;
    c_lo = std::min(c_lo, in.cost[r]);
    c_hi = std::max(c_hi, in.cost[r]);
    for (const ParetoSeries& s : in.series) {
      if (r >= s.error.size() || !drawable(s.error[r]) || skipped(s, r)) continue;
      const double e = std::abs(s.error[r]);
      e_min_all = std::min(e_min_all, e);
      if (e > 0) e_lo = std::min(e_lo, e);
      e_hi = std::max(e_hi, e);
    }
  }
  const bool any_cost = c_hi >= c_lo;
  const bool any_error = e_hi >= e_min_all;
  const bool log_x = any_cost && c_lo > 0 && c_hi / c_lo > 4;
  const bool log_y = any_error && e_lo < INFINITY && e_hi / e_lo > 10 && e_hi > 0;
  const auto shown = [&](std::size_t r, double e) {
    return has_cost(r) && drawable(e) && (!log_y || std::abs(e) > 0);
  };

  Canvas c(opt.width, opt.height);
  const int font = c.font_size(0.026);
  vtkSmartPointer<vtkChartXY> chart = new_chart(in.title, font);
  // Top right, over the room left above the points (the error axis reaches well above them).
  chart->GetLegend()->SetHorizontalAlignment(vtkChartLegend::RIGHT);
  chart->GetLegend()->SetVerticalAlignment(vtkChartLegend::TOP);

  ParetoLayout out;
  out.log_x = log_x;
  out.log_y = log_y;
  out.points.assign(in.series.size(), std::vector<std::array<int, 2>>(rows, {-1, -1}));
  std::vector<std::size_t> plotted;  // series drawn
  for (std::size_t k = 0; k < in.series.size(); ++k) {
    const ParetoSeries& s = in.series[k];
    auto table = vtkSmartPointer<vtkTable>::New();
    auto x = vtkSmartPointer<vtkDoubleArray>::New();
    x->SetName("cost");
    auto y = vtkSmartPointer<vtkDoubleArray>::New();
    y->SetName(s.name.c_str());
    for (std::size_t r = 0; r < rows && r < s.error.size(); ++r) {
      if (skipped(s, r) || !shown(r, s.error[r])) continue;
      x->InsertNextValue(in.cost[r]);
      y->InsertNextValue(std::abs(s.error[r]));
    }
    if (x->GetNumberOfValues() == 0) continue;
    table->AddColumn(x);
    table->AddColumn(y);
    vtkPlot* p = chart->AddPlot(vtkChart::POINTS);
    p->SetInputData(table, 0, 1);
    const unsigned char* col = kPalette[k % kColours];
    p->SetColor(col[0], col[1], col[2], 255);
    if (auto* pts = vtkPlotPoints::SafeDownCast(p)) {
      pts->SetMarkerStyle(vtkPlotPoints::CIRCLE);
      pts->SetMarkerSize(static_cast<float>(std::max(6, font * 2 / 3)));
    }
    plotted.push_back(k);
  }

  // Axis ranges, fixed here so that the map from data to pixels is known.
  std::array<double, 2> xr{0, 1}, yr{0, 1};
  if (any_cost) {
    if (log_x) {
      xr = {c_lo / 1.5, c_hi * 2.5};  // room on the right for the labels
    } else {
      const double span = std::max(c_hi - c_lo, 0.1 * std::max(c_hi, 1e-9));
      xr = {std::max(0.0, c_lo - 0.1 * span), c_hi + 0.45 * span};
    }
  }
  if (any_error) {
    if (log_y) {
      // Room for the legend above the points: a decade per three series.
      yr = {e_lo / 2, e_hi * 3 * std::pow(10.0, std::ceil(static_cast<double>(plotted.size() + 1) / 3))};
    } else {
      yr = {0, (e_hi > 0 ? e_hi : 1.0) * (1.25 + 0.12 * static_cast<double>(plotted.size() + 1))};
    }
  }
  if (in.reference >= 0 && has_cost(static_cast<std::size_t>(in.reference))) {
    // The reference row: a dashed vertical line over the whole error range.
    auto table = vtkSmartPointer<vtkTable>::New();
    auto x = vtkSmartPointer<vtkDoubleArray>::New();
    x->SetName("cost");
    auto y = vtkSmartPointer<vtkDoubleArray>::New();
    y->SetName("reference row");
    const double rc = in.cost[static_cast<std::size_t>(in.reference)];
    x->InsertNextValue(rc);
    x->InsertNextValue(rc);
    y->InsertNextValue(yr[0] > 0 ? yr[0] : 0.0);
    y->InsertNextValue(yr[1]);
    table->AddColumn(x);
    table->AddColumn(y);
    vtkPlot* line = chart->AddPlot(vtkChart::LINE);
    line->SetInputData(table, 0, 1);
    line->SetColor(90, 90, 90, 255);
    line->SetWidth(1.5);
    line->GetPen()->SetLineType(vtkPen::DASH_LINE);
  }
  style_axes(chart, in.x_title + (log_x ? " (log)" : ""),
             in.y_title + (log_y ? " (log; 0 not shown)" : ""), font);
  for (const int a : {vtkAxis::BOTTOM, vtkAxis::LEFT}) {
    vtkAxis* axis = chart->GetAxis(a);
    const bool bottom = a == vtkAxis::BOTTOM;
    axis->SetLogScale(bottom ? log_x : log_y);
    // A linear axis: ticks spaced for their labels to fit (the default crowds them). A log axis
    // keeps the default, which labels the decades.
    if (!(bottom ? log_x : log_y)) axis->SetTickLabelAlgorithm(vtkAxis::TICK_WILKINSON_EXTENDED);
    axis->SetBehavior(vtkAxis::FIXED);
    const std::array<double, 2>& r = bottom ? xr : yr;
    axis->SetUnscaledRange(r[0], r[1]);
  }

  // Each row's label beside its highest point (or, for a row without points, at the top).
  auto labels = vtkSmartPointer<PointLabels>::New();
  labels->chart = chart;
  labels->font = std::max(7, font - 2);
  for (std::size_t r = 0; r < rows; ++r) {
    if (!has_cost(r) || r >= in.labels.size()) continue;
    double top = -INFINITY;
    for (const std::size_t k : plotted) {
      const ParetoSeries& s = in.series[k];
      if (r < s.error.size() && !skipped(s, r) && shown(r, s.error[r])) {
        top = std::max(top, std::abs(s.error[r]));
      }
    }
    const bool reference = static_cast<int>(r) == in.reference;
    if (!(top > -INFINITY)) {
      if (!reference) continue;
      // The reference's label near the bottom of its line, below the legend.
      top = log_y ? yr[0] * 1.2 : 0.03 * yr[1];
    }
    labels->labels.push_back({in.cost[r], top, (reference ? "reference: " : "") + in.labels[r]});
  }

  auto scene = vtkSmartPointer<vtkContextScene>::New();
  const float W = static_cast<float>(opt.width), H = static_cast<float>(opt.height);
  chart->SetAutoSize(false);
  chart->SetSize(vtkRectf(0.01f * W, 0.01f * H, 0.98f * W, 0.97f * H));
  scene->AddItem(chart);
  scene->AddItem(labels);
  auto actor = vtkSmartPointer<vtkContextActor>::New();
  actor->SetScene(scene);
  c.renderer()->AddActor(actor);
  scene->SetRenderer(c.renderer());
  Image img = c.render();

  if (layout) {
    for (const std::size_t k : plotted) {
      const ParetoSeries& s = in.series[k];
      for (std::size_t r = 0; r < rows && r < s.error.size(); ++r) {
        if (skipped(s, r) || !shown(r, s.error[r])) continue;
        const std::array<float, 2> p = to_scene(chart, in.cost[r], std::abs(s.error[r]));
        out.points[k][r] = {static_cast<int>(std::floor(p[0])),
                            opt.height - 1 - static_cast<int>(std::floor(p[1]))};
      }
    }
    *layout = std::move(out);
  }
  return img;
}

}  // namespace hopper
