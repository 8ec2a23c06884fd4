// weighting_function (Fig. 4): the temporal f(s) and spatial g(s) kernels for several widths,
// as two line charts (vtkChartXY) side by side.
#include <vtkAxis.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContextActor.h>
#include <vtkContextScene.h>
#include <vtkDoubleArray.h>
#include <vtkPen.h>
#include <vtkPlot.h>
#include <vtkRenderer.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include "render/frame_common.hpp"
#include "render/images.hpp"

namespace hopper {

namespace {

// Line colours, one per width, in order.
constexpr unsigned char kPalette[][3] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                         {214, 39, 40},  {148, 103, 189}, {140, 86, 75}};

std::string width_name(const char* symbol, double w) {
  char text[48];
  std::snprintf(text, sizeof text, "%s = %g", symbol, w);
  return text;
}

// One chart: columns s, then one value column per width.
vtkSmartPointer<vtkChartXY> kernel_chart(const std::string& title, const char* x_title,
                                         const char* y_title, const char* symbol,
                                         const std::vector<double>& widths, double s_min,
                                         double s_max,
                                         const std::function<double(double, double)>& value,
                                         int font) {
  constexpr int kSamples = 401;
  auto table = vtkSmartPointer<vtkTable>::New();
  auto s = vtkSmartPointer<vtkDoubleArray>::New();
  s->SetName("s");
  s->SetNumberOfValues(kSamples);
  for (int k = 0; k < kSamples; ++k) s->SetValue(k, s_min + (s_max - s_min) * k / (kSamples - 1));
  table->AddColumn(s);
  for (const double w : widths) {
    auto col = vtkSmartPointer<vtkDoubleArray>::New();
    col->SetName(width_name(symbol, w).c_str());
    col->SetNumberOfValues(kSamples);
    for (int k = 0; k < kSamples; ++k) col->SetValue(k, value(w, s->GetValue(k)));
    table->AddColumn(col);
  }
  auto chart = vtkSmartPointer<vtkChartXY>::New();
  chart->SetTitle(title);
  chart->GetTitleProperties()->SetFontSize(font + 2);
  chart->GetTitleProperties()->SetColor(0, 0, 0);
  chart->SetShowLegend(true);
  chart->GetLegend()->GetLabelProperties()->SetFontSize(font);
  for (std::size_t k = 0; k < widths.size(); ++k) {
    vtkPlot* line = chart->AddPlot(vtkChart::LINE);
    line->SetInputData(table, 0, static_cast<vtkIdType>(k + 1));
    const unsigned char* c = kPalette[k % (sizeof kPalette / sizeof kPalette[0])];
    line->SetColor(c[0], c[1], c[2], 255);
    line->SetWidth(2.0);
  }
  for (const int a : {vtkAxis::BOTTOM, vtkAxis::LEFT}) {
    vtkAxis* axis = chart->GetAxis(a);
    axis->SetTitle(a == vtkAxis::BOTTOM ? x_title : y_title);
    axis->GetTitleProperties()->SetFontSize(font);
    axis->GetTitleProperties()->SetColor(0, 0, 0);
    axis->GetLabelProperties()->SetFontSize(font - 1);
    axis->GetLabelProperties()->SetColor(0, 0, 0);
  }
  chart->GetAxis(vtkAxis::BOTTOM)->SetBehavior(vtkAxis::FIXED);
  chart->GetAxis(vtkAxis::BOTTOM)->SetRange(s_min, s_max);
  return chart;
}

}  // namespace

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

  Canvas c(opt.width, opt.height);
  const int font = c.font_size(0.026);
  const std::string kernel = kernel_name(in.kernel);
  auto f_chart = kernel_chart(
      "(a) f(s), eq. 24, kernel " + kernel, "s [sqrt(d/g)]", "f(s) [1/sqrt(d/g)]", "L_t", lt,
      -1.02 * t_support, 1.02 * t_support,
      [&](double w, double s) { return TemporalKernel(in.kernel, w)(s); }, font);
  auto g_chart = kernel_chart(
      "(b) g(s), eq. 25, kernel " + kernel, "s [d]", "g(s) [1/d^3]", "L_p", lp, 0,
      1.02 * s_support, [&](double w, double s) { return SpatialKernel(in.kernel, w)(s); }, font);

  const float W = static_cast<float>(opt.width), H = static_cast<float>(opt.height);
  auto scene = vtkSmartPointer<vtkContextScene>::New();
  f_chart->SetAutoSize(false);
  f_chart->SetSize(vtkRectf(0.01f * W, 0.01f * H, 0.48f * W, 0.87f * H));
  g_chart->SetAutoSize(false);
  g_chart->SetSize(vtkRectf(0.51f * W, 0.01f * H, 0.48f * W, 0.87f * H));
  scene->AddItem(f_chart);
  scene->AddItem(g_chart);
  auto actor = vtkSmartPointer<vtkContextActor>::New();
  actor->SetScene(scene);
  c.renderer()->AddActor(actor);
  scene->SetRenderer(c.renderer());
  c.add_title("weighting_function (" + kernel + " kernel)  " +
              discharge_time_text(in.discharge_time));
  return c.render();
}

}  // namespace hopper
