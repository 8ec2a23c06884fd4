// What every image of the r-z (or x-z) plane shares: the off-screen window of this thread, the
// camera that puts a world box into the plot area, the title, the colour bar, the axes in d and
// the hopper's outline; and the geometry helpers the kinds draw with (discs, sticks, arrows as
// filled polygons in the plane y = const, so widths are in d and need no wide GL lines).
//
// Depth: the camera looks along +y from y = -1000, so a smaller y is drawn on top; each layer
// has its own y (kLayer*).
#pragma once

#include <vtkSmartPointer.h>
#include <vtkType.h>

#include <array>
#include <mutex>
#include <string>
#include <vector>

#include "render/image.hpp"
#include "render/images.hpp"

class vtkGenericOpenGLRenderWindow;
class vtkRenderer;
class vtkPolyData;
class vtkPoints;
class vtkCellArray;
class vtkDoubleArray;
class vtkScalarsToColors;
class vtkLookupTable;

namespace hopper {

// y of each layer: smaller is in front.
inline constexpr double kLayerOutline = -0.4;
inline constexpr double kLayerFront = -0.3;   // arrows, sticks, contour lines
inline constexpr double kLayerMiddle = -0.1;  // discs
inline constexpr double kLayerBack = 0.2;     // filled field maps

// Filled polygons with one scalar per point, built up shape by shape.
class ShapeBuilder {
 public:
  explicit ShapeBuilder(double layer_y);
  // A disc of `segments` sides about (x, z).
  void disc(double x, double z, double radius, double value, int segments = 20);
  // A stick (rectangle) from a to b of the given width.
  void stick(double ax, double az, double bx, double bz, double width, double value);
  // An arrow from (x, z) along (dx, dz), its whole shape scaled with its length.
  void arrow(double x, double z, double dx, double dz, double value);
  // A quad (a, b, c, d counter-clockwise) with a value per corner.
  void quad(const std::array<std::array<double, 2>, 4>& corners,
            const std::array<double, 4>& values);
  vtkSmartPointer<vtkPolyData> poly_data() const;
  bool empty() const;

 private:
  vtkIdType point(double x, double z, double value);
  double y_;
  vtkSmartPointer<vtkPoints> points_;
  vtkSmartPointer<vtkCellArray> polys_;
  vtkSmartPointer<vtkDoubleArray> values_;
};

// The rainbow of the paper's figures, blue (low) to red (high), over [lo, hi] (widened when
// lo == hi); `bands` > 0 gives that many discrete colours (filled contours).
vtkSmartPointer<vtkLookupTable> rainbow(double lo, double hi, int bands = 0);

// Nice axis limits: [lo, hi] widened to multiples of a step of 1, 2, 2.5 or 5 x 10^k giving
// about `target` intervals.
struct AxisRange {
  double lo = 0, hi = 1, step = 1;
  int labels = 2;
};
AxisRange nice_range(double lo, double hi, int target = 5);

// One image being drawn: a vtkGenericOpenGLRenderWindow on this thread's OSMesa context, white
// background, one renderer with a parallel camera. Each thread has its own context, but VTK's
// text and font caches (vtkTextRenderer, vtkFreeTypeTools) are process-wide singletons that are
// not safe to use from two threads at once (seen: crashes and different glyph pixels), so a
// Canvas holds a process-wide lock from construction to destruction: images are drawn one at a
// time, from whatever thread.
// The pixel map of a width x height image whose plot area (margins for the title, the axes and,
// with colour_bar, the colour bar) shows the world box, padded by 2 %: what Canvas::set_box sets,
// computed without drawing.
PlotFrame fit_plot_frame(int width, int height, double x_min, double x_max, double z_min,
                         double z_max, bool colour_bar);

class Canvas {
 public:
  Canvas(int width, int height);
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  // Fits the world box (widened to nice axis ranges) into the plot area, leaving margins for
  // the title, the axes and (with colour_bar) the colour bar; returns the pixel map.
  const PlotFrame& set_box(double x_min, double x_max, double z_min, double z_max,
                           bool colour_bar = true);
  const PlotFrame& frame() const { return frame_; }

  // Adds filled shapes coloured through lut (or in `rgb` when lut is null).
  void add_shapes(const ShapeBuilder& shapes, vtkScalarsToColors* lut,
                  std::array<double, 3> rgb = {0, 0, 0}, bool interpolate_before_mapping = false);
  void add_poly_data(vtkPolyData* data, vtkScalarsToColors* lut, std::array<double, 3> rgb,
                     bool interpolate_before_mapping, double y_shift = 0);
  void add_title(const std::string& text);
  void add_colour_bar(vtkScalarsToColors* lut, const std::string& title);
  void add_axes();
  void add_outline(const Outline& outline);
  // Renders and reads the pixels back.
  Image render();

  vtkRenderer* renderer();
  int font_size(double fraction_of_height) const;

 private:
  std::unique_lock<std::mutex> drawing_;
  int width_, height_;
  vtkSmartPointer<vtkGenericOpenGLRenderWindow> window_;
  vtkSmartPointer<vtkRenderer> renderer_;
  PlotFrame frame_;
  AxisRange x_axis_, z_axis_;
};

// "10", "60.5" (time_label) with the unit: "t = 10 sqrt(d/g)".
std::string discharge_time_text(double discharge_time);

}  // namespace hopper
