// A cylindrical wall about the z axis, particles inside: radius R, axial extent [z_min, z_max].
// A sphere at horizontal distance rho from the axis touches it when R - rho < r; the normal
// points from the wall towards the axis. A sphere on the axis can only touch a cylinder
// narrower than itself; then the normal is taken along -x rather than dividing by zero.
#pragma once

#include <cmath>

#include "sim/vec.hpp"

namespace hopper::walls {

struct Cylinder {
  double radius;
  double z_min, z_max;
};

inline bool touch(const Cylinder& w, const Vec3& x, double r, Vec3& n, double& delta) {
  if (x.z() < w.z_min || x.z() > w.z_max) return false;
  const double rho2 = x.x() * x.x() + x.y() * x.y();
  const double reach = w.radius - r;  // the sphere touches once rho > R - r
  if (reach > 0.0 && rho2 <= reach * reach) return false;
  const double rho = std::sqrt(rho2);
  delta = r - (w.radius - rho);
  if (rho > 0.0) {
    n = Vec3(-x.x() / rho, -x.y() / rho, 0.0);
  } else {
    n = Vec3(-1.0, 0.0, 0.0);
  }
  return true;
}

}  // namespace hopper::walls
