// The kinds drawn from a fields frame (Figs. 7-10): filled contour maps over the r-z plane,
// mirrored about the axis as in the paper; velocity_field as arrows over the speed.
#include <vtkContourFilter.h>
#include <vtkLookupTable.h>
#include <vtkPolyData.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "render/frame_common.hpp"
#include "render/images.hpp"
#include "render/run_renders.hpp"

namespace hopper {

namespace {

constexpr int kBands = 12;  // colours of a filled contour map

struct FieldKind {
  const char* kind;
  const char* dataset;
  int component;  // -1: the in-plane speed |(u_r, u_z)|
  const char* symbol;
  const char* unit;
};

// Tensors are row-major in (r, theta, z): rr 0, r-theta 1, rz 2, z-theta 7, zz 8.
constexpr FieldKind kFieldKinds[] = {
    {"density", "density", 0, "rho", "pi rho_p / 6"},
    {"velocity_field", "velocity", -1, "|(u_r, u_z)|", "sqrt(g d)"},
    {"stress_zz", "stress", 8, "T_zz", "pi rho_p d g / 6"},
    {"stress_rr", "stress", 0, "T_rr", "pi rho_p d g / 6"},
    {"stress_rz", "stress", 2, "T_rz", "pi rho_p d g / 6"},
    {"couple_stress_rtheta", "couple_stress", 1, "M_rtheta", "pi rho_p d^2 g / 6"},
    {"couple_stress_ztheta", "couple_stress", 7, "M_ztheta", "pi rho_p d^2 g / 6"},
};

const FieldKind& field_kind(std::string_view kind) {
  for (const FieldKind& k : kFieldKinds) {
    if (kind == k.kind) return k;
  }
  throw RenderInputError("\"" + std::string(kind) + "\" is not a field image kind");
}

const std::vector<double>& dataset(const FieldFrame& f, const std::string& name) {
  if (name == "density") return f.density;
  if (name == "velocity") return f.velocity;
  if (name == "stress") return f.stress;
  return f.couple_stress;
}

// Rows drawn: up to the highest one holding material (density > 0), when density is known,
// so that the empty top of a hopper does not squeeze the bed.
std::size_t rows_drawn(const FieldFrame& f) {
  const std::size_t nr = f.nr, nz = f.nz;
  std::size_t rows = nz;
  if (f.density.size() == nr * nz) {
    rows = 1;
    for (std::size_t iz = 0; iz < nz; ++iz) {
      for (std::size_t ir = 0; ir < nr; ++ir) {
        if (f.density[iz * nr + ir] > 0) rows = std::max(rows, iz + 2);
      }
    }
    rows = std::min(rows, nz);
  }
  return rows;
}

// The world box of a field image: mirrored about the axis, out to the grid or the wall.
std::array<double, 4> field_box(const FieldFrame& f, std::size_t rows, const ImageOptions& opt) {
  const double x_extent = std::max(f.r.back(), opt.outline.present ? opt.outline.radius : 0.0);
  return {-x_extent, x_extent, f.z.front(), f.z[rows - 1]};
}

}  // namespace

PlotFrame field_image_frame(const FieldFrame& f, const ImageOptions& opt) {
  if (f.nr == 0 || f.nz == 0 || f.r.size() != f.nr || f.z.size() != f.nz) {
    throw RenderInputError("the fields frame at discharge time " + time_label(f.discharge_time) +
                           " has no grid");
  }
  const auto b = field_box(f, rows_drawn(f), opt);
  return fit_plot_frame(opt.width, opt.height, b[0], b[1], b[2], b[3], true);
}

FieldQuantity field_quantity(std::string_view kind) {
  const FieldKind& k = field_kind(kind);
  return {k.dataset, k.component, std::string(k.kind) + " [" + k.unit + "]"};
}

Image render_field(const FieldFrame& f, std::string_view kind_name, const ImageOptions& opt) {
  const FieldKind& kind = field_kind(kind_name);
  const std::vector<double>& data = dataset(f, kind.dataset);
  const std::size_t nr = f.nr, nz = f.nz;
  const std::size_t per = kind.component < 0 ? 3 : (std::string(kind.dataset) == "density" ? 1 : 9);
  if (nr == 0 || nz == 0 || data.size() != nr * nz * per) {
    throw RenderInputError(std::string(kind.kind) + ": the fields frame at discharge time " +
                           time_label(f.discharge_time) + " has no " + kind.dataset +
                           " (averaging.fields)");
  }
  const auto value = [&](std::size_t iz, std::size_t ir) {
    const std::size_t p = iz * nr + ir;
    if (kind.component < 0) return std::hypot(data[p * 3 + 0], data[p * 3 + 2]);
    return data[p * per + static_cast<std::size_t>(kind.component)];
  };

  const std::size_t rows = rows_drawn(f);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t iz = 0; iz < rows; ++iz) {
    for (std::size_t ir = 0; ir < nr; ++ir) {
      lo = std::min(lo, value(iz, ir));
      hi = std::max(hi, value(iz, ir));
    }
  }
  if (kind.component < 0) lo = 0;
  auto lut = rainbow(lo, hi, kBands);

  // Columns mirrored about the axis: x = -r[nr-1] ... -r[1], r[0] ... r[nr-1].
  std::vector<double> xs;
  std::vector<std::size_t> col_r;
  for (std::size_t k = nr; k-- > 1;) {
    xs.push_back(-f.r[k]);
    col_r.push_back(k);
  }
  for (std::size_t k = 0; k < nr; ++k) {
    xs.push_back(f.r[k]);
    col_r.push_back(k);
  }

  Canvas c(opt.width, opt.height);
  const auto box = field_box(f, rows, opt);
  c.set_box(box[0], box[1], box[2], box[3]);

  ShapeBuilder map(kLayerBack);
  for (std::size_t iz = 0; iz + 1 < rows; ++iz) {
    for (std::size_t cx = 0; cx + 1 < xs.size(); ++cx) {
      const double x0 = xs[cx], x1 = xs[cx + 1], z0 = f.z[iz], z1 = f.z[iz + 1];
      map.quad({{{x0, z0}, {x1, z0}, {x1, z1}, {x0, z1}}},
               {value(iz, col_r[cx]), value(iz, col_r[cx + 1]), value(iz + 1, col_r[cx + 1]),
                value(iz + 1, col_r[cx])});
    }
  }
  // Colours interpolated per pixel through the banded table: filled contours.
  c.add_shapes(map, lut, {0, 0, 0}, true);
  if (!map.empty() && hi > lo) {
    auto contours = vtkSmartPointer<vtkContourFilter>::New();
    contours->SetInputData(map.poly_data());
    const double band = (hi - lo) / kBands;
    for (int k = 1; k < kBands; ++k) contours->SetValue(k - 1, lo + k * band);
    contours->Update();
    c.add_poly_data(contours->GetOutput(), nullptr, {0.25, 0.25, 0.25}, false,
                    kLayerFront - kLayerBack);
  }
  if (kind.component < 0) {
    // Arrows (u_r, u_z) at every few grid points, mirrored as u_x = -u_r on the left; lengths
    // proportional to the speed, the fastest 0.9 of the arrows' spacing.
    const std::size_t stride = std::max<std::size_t>(1, (xs.size() + 24) / 25);
    const double spacing = (nr > 1 ? f.r[1] - f.r[0] : 1.0) * static_cast<double>(stride);
    const double scale = hi > 0 ? 0.9 * spacing / hi : 0;
    ShapeBuilder arrows(kLayerFront);
    for (std::size_t iz = 0; iz < rows; iz += stride) {
      for (std::size_t cx = (xs.size() / 2) % stride; cx < xs.size(); cx += stride) {
        const std::size_t p = iz * nr + col_r[cx];
        const double sign = xs[cx] < 0 ? -1.0 : 1.0;
        arrows.arrow(xs[cx], f.z[iz], sign * scale * data[p * 3 + 0], scale * data[p * 3 + 2], 0);
      }
    }
    c.add_shapes(arrows, nullptr, {0, 0, 0});
  }
  c.add_colour_bar(lut, kind.component < 0 ? std::string("speed [") + kind.unit + "]"
                                           : field_quantity(kind_name).label);
  c.add_title(std::string(kind.kind) + " (" + kind.symbol + ")  " +
              discharge_time_text(f.discharge_time));
  c.add_outline(opt.outline);
  c.add_axes();
  return c.render();
}

}  // namespace hopper
