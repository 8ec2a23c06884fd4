// The image kinds drawn from in-memory data (SPEC.md image kinds; the paper's Figs. 1-4, 7-10).
// run_renders.* picks the data from a run directory; these functions only draw. Every image
// has a title (kind and discharge time), axes in d, the hopper's outline, z upward, and a colour
// bar naming its quantity and unit (the chart of the weighting functions has axis titles and a
// legend instead). The same input gives the same pixels.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "analysis/fields.hpp"
#include "analysis/kernels.hpp"
#include "render/image.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// The hopper's walls in the r-z plane: a cylinder of `radius` from z_bottom to z_top, and the
// bottom plate at z_bottom with a hole of `orifice_radius` (0: closed plate; no bottom when
// has_bottom is false).
struct Outline {
  bool present = false;
  double radius = 0;          // [d]
  double z_bottom = 0, z_top = 0;  // [d]
  bool has_bottom = false;
  double orifice_radius = 0;  // [d]
};

struct ImageOptions {
  int width = 1024, height = 768;  // [pixels] (render.width, render.height)
  std::string color_by = "speed";  // render.color_by, for `particles`
  Outline outline;
};

// The quantities `particles` can be coloured by (render.color_by): kColorBy, scene/render.hpp.

// The central section (SPEC.md): particles whose centre lies within 0.5 d of the plane y = 0,
// by storage index in the snapshot, in id order.
std::vector<std::size_t> central_section(const Snapshot& s, double half_width = 0.5);

// Fig. 1: the section's particles as discs of their radius, coloured by options.color_by.
// Throws RenderInputError for an unknown color_by.
Image render_particles(const Snapshot& s, const ImageOptions& options);
// Fig. 2: an arrow per section particle, its in-plane velocity (v_x, v_z), length proportional
// to the speed (the fastest 1.5 d), coloured by speed.
Image render_velocity_vectors(const Snapshot& s, const ImageOptions& options);
// Fig. 3: a stick between the centres of each pair of touching section particles, and from the
// centre to the contact point for wall contacts, width proportional to the normal force (the
// largest of the image 0.5 d), coloured by it; the discs faint below. Throws RenderInputError
// when the snapshot has no contacts.
Image render_force_network(const Snapshot& s, const ImageOptions& options);

// A line chart of one or more panels side by side under one title (Fig. 4 below; Figs. 5-6 of
// docs/paper.md through `hopper chart`): each panel a vtkChartXY with a line per series, in
// the palette's order, a legend, its title and axis titles. Points whose x or y is not finite
// are left out. The x axis spans [x_min, x_max] when x_min < x_max, otherwise the data's.
// Throws RenderInputError without panels, for a series whose x and y differ in length, or a
// panel with no finite point.
struct LineSeries {
  std::string name;           // legend entry
  std::vector<double> x, y;   // as many of each
};
struct LinePanel {
  std::string title, x_title, y_title;
  std::vector<LineSeries> series;
  double x_min = 0, x_max = 0;
};
struct LineChartInput {
  std::string title;
  std::vector<LinePanel> panels;
};
Image render_line_chart(const LineChartInput& in, const ImageOptions& options);

// Fig. 4: f(s) (eq. 24) for several L_t and g(s) (eq. 25) for several L_p, as a line chart of
// two panels (render_line_chart), for the scene's kernel; the scene's own widths are among
// those drawn.
struct WeightingInput {
  KernelKind kernel = KernelKind::SB;
  double spatial_width = 4, temporal_width = 4;  // the scene's L_p [d], L_t [sqrt(d/g)]
  double discharge_time = 0;                     // for the title [sqrt(d/g)]
};
Image render_weighting_function(const WeightingInput& in, const ImageOptions& options);

// `hopper sweep`'s pareto.png: the error of each row of a sweep against what it cost, one
// point per row and error series, each row labelled with its varied values; the reference row
// as a dashed vertical line at its cost (its points drawn only for the series that are not
// relative to it). Errors are drawn as
// |value|. An axis is logarithmic when its values span more than a factor 4 (cost) or 10
// (error) and are all > 0; points that a log axis cannot show (0, NaN) are left out, as are
// series with no point to draw.
struct ParetoSeries {
  std::string name;           // legend entry, e.g. "discharge_rate_error"
  std::vector<double> error;  // per row; NaN: none
  // An error against the reference row (0 there by definition, so the reference is not drawn);
  // false for an error against something else (a closed form), drawn on every row.
  bool relative_to_reference = true;
};
struct ParetoInput {
  std::string title;
  std::string x_title = "wall time [s]";
  std::string y_title = "|relative error|";
  std::vector<double> cost;         // per row (x); rows with a cost that is not > 0 are left out
  std::vector<std::string> labels;  // per row
  std::vector<ParetoSeries> series;
  int reference = -1;  // the reference row (-1: none drawn)
};
// Where the points fell in the image (pixel column, row from the top), per series and row;
// {-1, -1} for a point not drawn. And the axes chosen.
struct ParetoLayout {
  std::vector<std::vector<std::array<int, 2>>> points;
  bool log_x = false, log_y = false;
  std::array<unsigned char, 3> colour(std::size_t series) const;  // of the series' markers
};
Image render_pareto(const ParetoInput& in, const ImageOptions& options,
                    ParetoLayout* layout = nullptr);

// Figs. 7-10: a field of the frame as a filled contour map over the r-z plane mirrored about
// the axis (x = -r on the left); velocity_field as arrows (u_r, u_z) over the speed. `kind` is
// one of the field kinds of run_renders.hpp. Throws RenderInputError when the frame lacks the
// field or the kind is not a field kind.
Image render_field(const FieldFrame& frame, std::string_view kind, const ImageOptions& options);
// The pixel map render_field gives every field kind of this frame (its box follows the frame:
// the rows up to the material), computed from the grid and density alone, without drawing.
PlotFrame field_image_frame(const FieldFrame& frame, const ImageOptions& options);

// What a field kind shows: the dataset and component of fields.h5 and the colour bar's title.
struct FieldQuantity {
  std::string dataset;   // "stress"
  int component = 0;     // into the 1, 3 or 9 values per point (-1: the in-plane speed)
  std::string label;     // "stress_zz [pi rho_p d g / 6]"
};
FieldQuantity field_quantity(std::string_view kind);

}  // namespace hopper
