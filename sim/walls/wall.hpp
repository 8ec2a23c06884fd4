// The walls of a scene: a fixed set of types chosen by a switch, never a virtual call.
// A wall is a body of infinite mass and radius at rest; its contacts go through the same
// contact law as particle pairs (sim/contact/contact_law.hpp).
#pragma once

#include <cmath>

#include "scene/scene.hpp"
#include "sim/vec.hpp"
#include "sim/walls/bottom.hpp"
#include "sim/walls/cylinder.hpp"
#include "sim/walls/plane.hpp"

namespace hopper {

struct Wall {
  WallType type = WallType::Plane;
  walls::Plane plane{};
  walls::Cylinder cylinder{};
  walls::Bottom bottom{};
  double friction = 0;

  // Sets n (from the wall to the centre) and the overlap when a sphere of radius r at x
  // touches it. `orifice_open` matters only for a bottom.
  bool touch(const Vec3& x, double r, bool orifice_open, Vec3& n, double& delta) const {
    switch (type) {
      case WallType::Plane:
        return walls::touch(plane, x, r, n, delta);
      case WallType::Cylinder:
        return walls::touch(cylinder, x, r, n, delta);
      case WallType::Bottom:
        return walls::touch(bottom, orifice_open, x, r, n, delta);
    }
    return false;
  }

  // Whether a sphere of radius r at x could touch the wall after moving up to half of `skin`:
  // a superset of touch(), for the list of candidates kept between neighbour-list builds. The
  // bottom counts as closed (its plate and plug cover more than the open annulus).
  bool near(const Vec3& x, double r, double skin) const {
    const double reach = r + skin;
    switch (type) {
      case WallType::Plane:
        return (x - plane.point).dot(plane.normal) < reach;
      case WallType::Cylinder: {
        if (x.z() < cylinder.z_min - skin || x.z() > cylinder.z_max + skin) return false;
        const double inner = cylinder.radius - reach;
        return inner <= 0.0 || x.x() * x.x() + x.y() * x.y() > inner * inner;
      }
      case WallType::Bottom:
        return std::abs(x.z() - bottom.z) < reach;
    }
    return true;
  }
};

Wall make_wall(const WallDef& def);

}  // namespace hopper
