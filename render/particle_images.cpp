// The kinds drawn from a snapshot's central section: particles (Fig. 1), velocity_vectors
// (Fig. 2), force_network (Fig. 3).
#include <vtkLookupTable.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <unordered_map>

#include "render/frame_common.hpp"
#include "render/images.hpp"
#include "render/run_renders.hpp"

namespace hopper {

namespace {

struct ColourQuantity {
  std::string name, label;
  bool from_zero;  // the colour range starts at 0 (magnitudes)
  std::function<double(const Snapshot&, std::size_t)> value;
};

const std::vector<ColourQuantity>& colour_quantities() {
  static const std::vector<ColourQuantity> q = {
      {"speed", "speed [sqrt(g d)]", true,
       [](const Snapshot& s, std::size_t i) { return s.velocity[i].norm(); }},
      {"velocity_x", "v_x [sqrt(g d)]", false,
       [](const Snapshot& s, std::size_t i) { return s.velocity[i].x(); }},
      {"velocity_y", "v_y [sqrt(g d)]", false,
       [](const Snapshot& s, std::size_t i) { return s.velocity[i].y(); }},
      {"velocity_z", "v_z [sqrt(g d)]", false,
       [](const Snapshot& s, std::size_t i) { return s.velocity[i].z(); }},
      {"angular_speed", "angular speed [sqrt(g/d)]", true,
       [](const Snapshot& s, std::size_t i) { return s.angular_velocity[i].norm(); }},
      {"radius", "radius [d]", false, [](const Snapshot& s, std::size_t i) { return s.radius[i]; }},
      {"height", "z [d]", false,
       [](const Snapshot& s, std::size_t i) { return s.position[i].z(); }},
      {"id", "id", false,
       [](const Snapshot& s, std::size_t i) { return static_cast<double>(s.id[i]); }},
  };
  return q;
}

const ColourQuantity& colour_quantity(const std::string& name) {
  for (const ColourQuantity& q : colour_quantities()) {
    if (q.name == name) return q;
  }
  std::string known;
  for (const ColourQuantity& q : colour_quantities()) known += (known.empty() ? "" : ", ") + q.name;
  throw RenderInputError("render.color_by: unknown quantity \"" + name + "\" (one of " + known +
                         ")");
}

// The world box of a section image: the hopper's width and every drawn particle.
struct Box {
  double x_min, x_max, z_min, z_max;
};

Box section_box(const Snapshot& s, const std::vector<std::size_t>& section, const Outline& o) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, z0 = x0, z1 = -x0;
  for (const std::size_t i : section) {
    x0 = std::min(x0, s.position[i].x() - s.radius[i]);
    x1 = std::max(x1, s.position[i].x() + s.radius[i]);
    z0 = std::min(z0, s.position[i].z() - s.radius[i]);
    z1 = std::max(z1, s.position[i].z() + s.radius[i]);
  }
  if (o.present) {
    x0 = std::min(x0, -o.radius);
    x1 = std::max(x1, o.radius);
    z0 = std::min(z0, o.z_bottom);
    // The outline's top only when nothing is drawn: a hopper is usually far from full.
    if (section.empty()) z1 = o.z_top;
  }
  if (!(x1 > x0)) x0 = -1, x1 = 1;
  if (!(z1 > z0)) z0 = 0, z1 = 1;
  return {x0, x1, z0, z1};
}

// Title, outline and axes, the same for the three kinds.
void finish(Canvas& c, const std::string& title, const Outline& outline) {
  c.add_title(title);
  c.add_outline(outline);
  c.add_axes();
}

}  // namespace

std::vector<std::size_t> central_section(const Snapshot& s, double half_width) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    if (std::abs(s.position[i].y()) < half_width) out.push_back(i);
  }
  std::sort(out.begin(), out.end(), [&](std::size_t a, std::size_t b) { return s.id[a] < s.id[b]; });
  return out;
}

Image render_particles(const Snapshot& s, const ImageOptions& opt) {
  const ColourQuantity& q = colour_quantity(opt.color_by);
  const std::vector<std::size_t> section = central_section(s);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const std::size_t i : section) {
    const double v = q.value(s, i);
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (section.empty()) lo = hi = 0;
  if (q.from_zero) lo = 0;
  auto lut = rainbow(lo, hi);

  Canvas c(opt.width, opt.height);
  const Box b = section_box(s, section, opt.outline);
  c.set_box(b.x_min, b.x_max, b.z_min, b.z_max);
  ShapeBuilder discs(kLayerMiddle);
  for (const std::size_t i : section) {
    discs.disc(s.position[i].x(), s.position[i].z(), s.radius[i], q.value(s, i));
  }
  c.add_shapes(discs, lut);
  c.add_colour_bar(lut, q.label);
  finish(c, "particles (central section)  " + discharge_time_text(s.discharge_time), opt.outline);
  return c.render();
}

Image render_velocity_vectors(const Snapshot& s, const ImageOptions& opt) {
  const std::vector<std::size_t> section = central_section(s);
  double fastest = 0, top_speed = 0;
  for (const std::size_t i : section) {
    fastest = std::max(fastest, std::hypot(s.velocity[i].x(), s.velocity[i].z()));
    top_speed = std::max(top_speed, s.velocity[i].norm());
  }
  auto lut = rainbow(0, top_speed);
  Canvas c(opt.width, opt.height);
  const Box b = section_box(s, section, opt.outline);
  c.set_box(b.x_min, b.x_max, b.z_min, b.z_max);
  // Lengths proportional to the in-plane speed, the fastest 1.5 d.
  const double scale = fastest > 0 ? 1.5 / fastest : 0;
  ShapeBuilder arrows(kLayerFront);
  for (const std::size_t i : section) {
    arrows.arrow(s.position[i].x(), s.position[i].z(), scale * s.velocity[i].x(),
                 scale * s.velocity[i].z(), s.velocity[i].norm());
  }
  c.add_shapes(arrows, lut);
  c.add_colour_bar(lut, "speed [sqrt(g d)]");
  finish(c, "velocity_vectors (central section)  " + discharge_time_text(s.discharge_time),
         opt.outline);
  return c.render();
}

Image render_force_network(const Snapshot& s, const ImageOptions& opt) {
  if (!s.has_contacts) {
    throw RenderInputError("force_network: the snapshot at discharge time " +
                           time_label(s.discharge_time) +
                           " has no contacts (output.contacts was false)");
  }
  const std::vector<std::size_t> section = central_section(s);
  std::unordered_map<std::int64_t, std::size_t> index;
  for (const std::size_t i : section) index.emplace(s.id[i], i);

  // The sticks of the section: pairs with both centres in it, and its wall contacts.
  struct Stick {
    double ax, az, bx, bz, force;
  };
  std::vector<Stick> sticks;
  double largest = 0;
  for (const ContactRecord& r : s.contacts) {
    const auto a = index.find(r.i);
    if (a == index.end()) continue;
    const Vec3& pa = s.position[a->second];
    Vec3 pb;
    if (r.j < 0) {
      pb = r.point;
    } else {
      const auto bj = index.find(r.j);
      if (bj == index.end()) continue;
      pb = s.position[bj->second];
    }
    const double f = r.normal_force.norm();
    sticks.push_back({pa.x(), pa.z(), pb.x(), pb.z(), f});
    largest = std::max(largest, f);
  }
  auto lut = rainbow(0, largest);
  Canvas c(opt.width, opt.height);
  const Box b = section_box(s, section, opt.outline);
  c.set_box(b.x_min, b.x_max, b.z_min, b.z_max);
  // The particles faintly, so that the sticks read against the bed.
  ShapeBuilder discs(kLayerMiddle);
  for (const std::size_t i : section) discs.disc(s.position[i].x(), s.position[i].z(), s.radius[i], 0);
  c.add_shapes(discs, nullptr, {0.88, 0.88, 0.88});
  // Widths proportional to the normal force, the largest of this image 0.5 d (Fig. 3 scales
  // each time on its own).
  ShapeBuilder lines(kLayerFront);
  const double per_force = largest > 0 ? 0.5 / largest : 0;
  for (const Stick& k : sticks) lines.stick(k.ax, k.az, k.bx, k.bz, per_force * k.force, k.force);
  c.add_shapes(lines, lut);
  c.add_colour_bar(lut, "normal force [m g]");
  finish(c, "force_network (central section)  " + discharge_time_text(s.discharge_time),
         opt.outline);
  return c.render();
}

}  // namespace hopper
