#include "render/frame_common.hpp"

#include <vtkActor.h>
#include <vtkActor2D.h>
#include <vtkAxisActor2D.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCoordinate.h>
#include <vtkDoubleArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkLookupTable.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkProperty2D.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "render/osmesa_context.hpp"
#include "render/run_renders.hpp"

namespace hopper {

// ---------------------------------------------------------------------------------------------
// Shapes

ShapeBuilder::ShapeBuilder(double layer_y)
    : y_(layer_y),
      points_(vtkSmartPointer<vtkPoints>::New()),
      polys_(vtkSmartPointer<vtkCellArray>::New()),
      values_(vtkSmartPointer<vtkDoubleArray>::New()) {
  points_->SetDataTypeToDouble();
  values_->SetName("value");
}

vtkIdType ShapeBuilder::point(double x, double z, double value) {
  values_->InsertNextValue(value);
  return points_->InsertNextPoint(x, y_, z);
}

void ShapeBuilder::disc(double x, double z, double radius, double value, int segments) {
  const vtkIdType first = points_->GetNumberOfPoints();
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * M_PI * k / segments;
    point(x + radius * std::cos(a), z + radius * std::sin(a), value);
  }
  polys_->InsertNextCell(segments);
  for (int k = 0; k < segments; ++k) polys_->InsertCellPoint(first + k);
}

void ShapeBuilder::stick(double ax, double az, double bx, double bz, double width, double value) {
  const double dx = bx - ax, dz = bz - az;
  const double len = std::hypot(dx, dz);
  if (len <= 0 || width <= 0) return;
  const double nx = -dz / len * width / 2, nz = dx / len * width / 2;
  const vtkIdType ids[4] = {point(ax - nx, az - nz, value), point(bx - nx, bz - nz, value),
                            point(bx + nx, bz + nz, value), point(ax + nx, az + nz, value)};
  polys_->InsertNextCell(4, ids);
}

void ShapeBuilder::arrow(double x, double z, double dx, double dz, double value) {
  const double len = std::hypot(dx, dz);
  if (len <= 0) return;
  // Unit frame along (t) and across (n) the arrow; shape in units of its length.
  const double tx = dx / len, tz = dz / len, nx = -tz, nz = tx;
  const double shaft_half = 0.06 * len, head_half = 0.2 * len, shaft_len = 0.65 * len;
  const auto at = [&](double along, double across) {
    return std::array<double, 2>{x + tx * along + nx * across, z + tz * along + nz * across};
  };
  const auto a = at(0, -shaft_half), b = at(shaft_len, -shaft_half), c = at(shaft_len, shaft_half),
             d = at(0, shaft_half);
  const vtkIdType shaft[4] = {point(a[0], a[1], value), point(b[0], b[1], value),
                              point(c[0], c[1], value), point(d[0], d[1], value)};
  polys_->InsertNextCell(4, shaft);
  const auto h1 = at(shaft_len, -head_half), h2 = at(len, 0), h3 = at(shaft_len, head_half);
  const vtkIdType head[3] = {point(h1[0], h1[1], value), point(h2[0], h2[1], value),
                             point(h3[0], h3[1], value)};
  polys_->InsertNextCell(3, head);
}

void ShapeBuilder::quad(const std::array<std::array<double, 2>, 4>& corners,
                        const std::array<double, 4>& values) {
  vtkIdType ids[4];
  for (int k = 0; k < 4; ++k) ids[k] = point(corners[k][0], corners[k][1], values[k]);
  polys_->InsertNextCell(4, ids);
}

vtkSmartPointer<vtkPolyData> ShapeBuilder::poly_data() const {
  auto pd = vtkSmartPointer<vtkPolyData>::New();
  pd->SetPoints(points_);
  pd->SetPolys(polys_);
  pd->GetPointData()->SetScalars(values_);
  return pd;
}

bool ShapeBuilder::empty() const { return polys_->GetNumberOfCells() == 0; }

// ---------------------------------------------------------------------------------------------
// Colours and ranges

vtkSmartPointer<vtkLookupTable> rainbow(double lo, double hi, int bands) {
  if (!(hi > lo)) {
    const double pad = std::max(1e-12, 1e-6 * std::abs(lo));
    lo -= pad;
    hi += pad;
  }
  auto lut = vtkSmartPointer<vtkLookupTable>::New();
  lut->SetNumberOfTableValues(bands > 0 ? bands : 256);
  lut->SetHueRange(0.667, 0.0);
  lut->SetSaturationRange(1, 1);
  lut->SetValueRange(1, 1);
  lut->SetTableRange(lo, hi);
  lut->Build();
  return lut;
}

AxisRange nice_range(double lo, double hi, int target) {
  if (!(hi > lo)) {
    lo -= 0.5;
    hi += 0.5;
  }
  const double raw = (hi - lo) / std::max(1, target);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * p;
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (m * p >= raw * (1 - 1e-9)) {
      step = m * p;
      break;
    }
  }
  AxisRange r;
  r.step = step;
  r.lo = std::ceil(lo / step - 1e-9) * step;
  r.hi = std::floor(hi / step + 1e-9) * step;
  if (r.hi <= r.lo) {  // no two nice ticks inside: the ends themselves
    r.lo = lo;
    r.hi = hi;
    r.step = hi - lo;
  }
  r.labels = static_cast<int>(std::lround((r.hi - r.lo) / r.step)) + 1;
  return r;
}

std::string discharge_time_text(double discharge_time) {
  return "t = " + time_label(discharge_time) + " sqrt(d/g)";
}

// ---------------------------------------------------------------------------------------------
// Canvas

namespace {

// Fractions of the image kept free around the plot area.
constexpr double kLeft = 0.11, kBottom = 0.11, kTop = 0.10;
constexpr double kRightWithBar = 0.24, kRight = 0.05;

void style_text(vtkTextProperty* p, int size) {
  p->SetFontFamilyToArial();
  p->SetFontSize(size);
  p->SetColor(0, 0, 0);
  p->SetBold(false);
  p->SetItalic(false);
  p->SetShadow(false);
}

}  // namespace

namespace {

std::mutex& drawing_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

Canvas::Canvas(int width, int height)
    : drawing_(drawing_mutex()), width_(width), height_(height) {
  make_offscreen_current(width, height);
  window_ = vtkSmartPointer<vtkGenericOpenGLRenderWindow>::New();
  window_->SetSize(width, height);
  window_->SetOffScreenRendering(1);
  window_->SetMultiSamples(0);  // the same pixels every time, and cheaper
  window_->SetIsCurrent(true);
  window_->SetReadyForRendering(true);
  renderer_ = vtkSmartPointer<vtkRenderer>::New();
  renderer_->SetBackground(1, 1, 1);
  window_->AddRenderer(renderer_);
  frame_.width = width;
  frame_.height = height;
}

Canvas::~Canvas() {
  // Release GL resources while this thread's context is still current.
  if (window_) window_->Finalize();
}

vtkRenderer* Canvas::renderer() { return renderer_; }

int Canvas::font_size(double fraction_of_height) const {
  return std::max(7, static_cast<int>(std::lround(fraction_of_height * height_)));
}

PlotFrame fit_plot_frame(int width, int height, double x_min, double x_max, double z_min,
                         double z_max, bool colour_bar) {
  // The box a little larger than asked, so that nothing touches the axes.
  const double pad = 0.02 * std::max(x_max - x_min, z_max - z_min);
  PlotFrame f;
  f.width = width;
  f.height = height;
  f.x_min = x_min - pad;
  f.x_max = x_max + pad;
  f.z_min = z_min - pad;
  f.z_max = z_max + pad;
  const double W = width, H = height;
  const double left = kLeft * W, right = W - (colour_bar ? kRightWithBar : kRight) * W;
  const double bottom = kBottom * H, top = H - kTop * H;
  const double k = std::max((f.x_max - f.x_min) / (right - left), (f.z_max - f.z_min) / (top - bottom));
  f.world_per_pixel = k;
  // The box centre lands on the plot area's centre (display coordinates: y up from the bottom).
  const double pcx = 0.5 * (left + right), pcy = 0.5 * (bottom + top);
  f.center_x = 0.5 * (f.x_min + f.x_max) - k * (pcx - W / 2);
  f.center_z = 0.5 * (f.z_min + f.z_max) - k * (pcy - H / 2);
  return f;
}

const PlotFrame& Canvas::set_box(double x_min, double x_max, double z_min, double z_max,
                                 bool colour_bar) {
  frame_ = fit_plot_frame(width_, height_, x_min, x_max, z_min, z_max, colour_bar);
  PlotFrame& f = frame_;
  // Ticks at nice values inside the box, about five intervals along the longer side.
  const double span_x = f.x_max - f.x_min, span_z = f.z_max - f.z_min;
  const int target_x = span_x >= span_z ? 5 : std::clamp(static_cast<int>(6 * span_x / span_z), 2, 5);
  const int target_z = span_z >= span_x ? 5 : std::clamp(static_cast<int>(6 * span_z / span_x), 2, 5);
  // More intervals when too few nice ticks fall inside the box.
  const auto ticks = [](double lo, double hi, int target) {
    AxisRange r = nice_range(lo, hi, target);
    for (int t = target + 1; r.labels < 3 && t <= 10; ++t) r = nice_range(lo, hi, t);
    return r;
  };
  x_axis_ = ticks(f.x_min, f.x_max, target_x);
  z_axis_ = ticks(f.z_min, f.z_max, target_z);
  const double k = f.world_per_pixel, H = height_;

  vtkCamera* cam = renderer_->GetActiveCamera();
  cam->ParallelProjectionOn();
  cam->SetPosition(f.center_x, -1000, f.center_z);
  cam->SetFocalPoint(f.center_x, 0, f.center_z);
  cam->SetViewUp(0, 0, 1);
  cam->SetParallelScale(k * H / 2);
  cam->SetClippingRange(990, 1010);
  return frame_;
}

void Canvas::add_poly_data(vtkPolyData* data, vtkScalarsToColors* lut, std::array<double, 3> rgb,
                           bool interpolate_before_mapping, double y_shift) {
  auto mapper = vtkSmartPointer<vtkPolyDataMapper>::New();
  mapper->SetInputData(data);
  if (lut) {
    mapper->SetLookupTable(lut);
    mapper->SetUseLookupTableScalarRange(true);
    mapper->ScalarVisibilityOn();
    mapper->SetColorModeToMapScalars();
    mapper->SetScalarModeToUsePointData();
    mapper->SetInterpolateScalarsBeforeMapping(interpolate_before_mapping);
  } else {
    mapper->ScalarVisibilityOff();
  }
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(rgb[0], rgb[1], rgb[2]);
  actor->GetProperty()->LightingOff();  // flat colours: the plane faces the camera anyway
  actor->SetPosition(0, y_shift, 0);
  renderer_->AddActor(actor);
}

void Canvas::add_shapes(const ShapeBuilder& shapes, vtkScalarsToColors* lut,
                        std::array<double, 3> rgb, bool interpolate_before_mapping) {
  if (shapes.empty()) return;
  add_poly_data(shapes.poly_data(), lut, rgb, interpolate_before_mapping);
}

void Canvas::add_title(const std::string& text) {
  auto t = vtkSmartPointer<vtkTextActor>::New();
  t->SetInput(text.c_str());
  style_text(t->GetTextProperty(), font_size(0.04));
  t->GetTextProperty()->SetJustificationToCentered();
  t->GetTextProperty()->SetVerticalJustificationToTop();
  t->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  t->SetPosition(0.5, 0.975);
  renderer_->AddActor2D(t);
}

void Canvas::add_colour_bar(vtkScalarsToColors* lut, const std::string& title) {
  auto bar = vtkSmartPointer<vtkScalarBarActor>::New();
  bar->SetLookupTable(lut);
  // The quantity over its unit, on two lines: "stress_zz" / "[pi rho_p d g / 6]".
  std::string text = title;
  if (const std::size_t b = text.find(" ["); b != std::string::npos) text[b] = '\n';
  bar->SetTitle(text.c_str());
  bar->SetOrientationToVertical();
  bar->SetNumberOfLabels(5);
  bar->SetLabelFormat("%-#7.3g");
  bar->SetMaximumNumberOfColors(256);
  bar->UnconstrainedFontSizeOn();
  bar->SetTextPositionToSucceedScalarBar();
  style_text(bar->GetTitleTextProperty(), font_size(0.026));
  bar->GetTitleTextProperty()->SetJustificationToLeft();
  style_text(bar->GetLabelTextProperty(), font_size(0.028));
  bar->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  bar->SetPosition(1 - kRightWithBar + 0.03, kBottom);
  bar->SetPosition2(kRightWithBar - 0.04, 1 - kBottom - kTop - 0.06);  // room for its title
  bar->SetBarRatio(0.25);
  renderer_->AddActor2D(bar);
}

void Canvas::add_axes() {
  const PlotFrame& f = frame_;
  const auto axis = [&](double x1, double z1, double x2, double z2, double r1, double r2,
                        int labels, const char* title) {
    auto a = vtkSmartPointer<vtkAxisActor2D>::New();
    a->GetPositionCoordinate()->SetCoordinateSystemToWorld();
    a->GetPositionCoordinate()->SetValue(x1, kLayerOutline, z1);
    a->GetPosition2Coordinate()->SetCoordinateSystemToWorld();
    a->GetPosition2Coordinate()->SetValue(x2, kLayerOutline, z2);
    a->SetRange(r1, r2);
    a->SetNumberOfLabels(labels);
    a->AdjustLabelsOff();
    a->SetLabelFormat("%g");
    a->SetTitle(title);
    a->SetTitleVisibility(title[0] != 0);
    a->UseFontSizeFromPropertyOn();
    a->SetTickLength(std::max(3, font_size(0.01)));
    a->SetTickOffset(2);
    style_text(a->GetLabelTextProperty(), font_size(0.028));
    style_text(a->GetTitleTextProperty(), font_size(0.03));
    a->GetProperty()->SetColor(0, 0, 0);
    renderer_->AddActor2D(a);
  };
  // Labels go on the right of the direction of travel: below a left-to-right axis, left of a
  // top-to-bottom one. The axes run between the first and last nice tick, on the box's edges.
  axis(x_axis_.lo, f.z_min, x_axis_.hi, f.z_min, x_axis_.lo, x_axis_.hi, x_axis_.labels, "x [d]");
  axis(f.x_min, z_axis_.hi, f.x_min, z_axis_.lo, z_axis_.hi, z_axis_.lo, z_axis_.labels, "");
  // The vertical axis's title above its top, where it cannot meet the labels.
  auto t = vtkSmartPointer<vtkTextActor>::New();
  t->SetInput("z [d]");
  style_text(t->GetTextProperty(), font_size(0.03));
  t->GetTextProperty()->SetJustificationToCentered();
  t->GetTextProperty()->SetVerticalJustificationToBottom();
  const std::array<int, 2> top = f.to_pixel(f.x_min, f.z_max);
  t->GetPositionCoordinate()->SetCoordinateSystemToDisplay();
  t->SetPosition(top[0], height_ - top[1] + 2);
  renderer_->AddActor2D(t);
}

void Canvas::add_outline(const Outline& o) {
  if (!o.present) return;
  // Walls as sticks two pixels wide, so that they need no wide GL lines.
  const double w = 2.5 * frame_.world_per_pixel;
  ShapeBuilder walls(kLayerOutline);
  // Up to the hopper's top or the box's, whichever is lower: a tall hopper is mostly empty.
  const double top = std::min(o.z_top > o.z_bottom ? o.z_top : frame_.z_max, frame_.z_max);
  for (const double side : {-1.0, 1.0}) {
    walls.stick(side * o.radius, top, side * o.radius, o.z_bottom - w / 2, w, 0);
    if (o.has_bottom && o.radius > o.orifice_radius) {
      walls.stick(side * o.radius, o.z_bottom, side * o.orifice_radius, o.z_bottom, w, 0);
    }
  }
  add_shapes(walls, nullptr, {0, 0, 0});
}

Image Canvas::render() {
  make_offscreen_current(width_, height_);
  window_->Render();
  auto grab = vtkSmartPointer<vtkWindowToImageFilter>::New();
  grab->SetInput(window_);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->ShouldRerenderOff();
  grab->Update();
  vtkImageData* img = grab->GetOutput();
  int dims[3];
  img->GetDimensions(dims);
  if (dims[0] != width_ || dims[1] != height_) {
    throw std::runtime_error("rendered image is " + std::to_string(dims[0]) + " x " +
                             std::to_string(dims[1]) + ", not the asked " +
                             std::to_string(width_) + " x " + std::to_string(height_));
  }
  auto* data = vtkUnsignedCharArray::SafeDownCast(img->GetPointData()->GetScalars());
  if (!data || data->GetNumberOfComponents() != 3) {
    throw std::runtime_error("rendered image has no RGB pixels");
  }
  Image out;
  out.width = width_;
  out.height = height_;
  out.frame = frame_;
  out.rgb.resize(static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * 3);
  const std::size_t row = static_cast<std::size_t>(width_) * 3;
  const unsigned char* src = data->GetPointer(0);
  // VTK's rows start at the bottom; the image's at the top.
  for (int y = 0; y < height_; ++y) {
    std::copy_n(src + static_cast<std::size_t>(y) * row, row,
                out.rgb.data() + static_cast<std::size_t>(height_ - 1 - y) * row);
  }
  return out;
}

}  // namespace hopper
