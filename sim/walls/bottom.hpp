// The hopper's flat bottom: the plane z = z0 with a central circular orifice of radius R0,
// closed by a plug until a stage opens it.
//
// Closed, it is the plane z = z0. Open, it is the annulus {z = z0, rho >= R0} of zero
// thickness: a sphere above the plate touches the plate, and a sphere over the hole can touch
// the orifice's rim edge, the circle rho = R0; its contact runs along the line from the nearest
// rim point to the centre. The two cases agree at rho = R0, so a sphere rolling over the edge
// feels a continuous normal. On the axis every rim point is equally near; the one on +x is used.
#pragma once

#include <cmath>

#include "sim/vec.hpp"

namespace hopper::walls {

struct Bottom {
  double z;
  double orifice_radius;
};

inline bool touch(const Bottom& w, bool open, const Vec3& x, double r, Vec3& n, double& delta) {
  const double dz = x.z() - w.z;
  if (dz >= r || dz <= -r) return false;  // farther than r from the plane: from anything in it
  const double rho2 = x.x() * x.x() + x.y() * x.y();
  const double r0 = w.orifice_radius;
  if (!open || rho2 >= r0 * r0) {
    // On the plate (or the plug): a plane contact, from whichever side the centre is.
    n = Vec3(0.0, 0.0, dz >= 0.0 ? 1.0 : -1.0);
    delta = r - std::abs(dz);
    return true;
  }
  // Over the hole: the rim edge.
  const double rho = std::sqrt(rho2);
  Vec3 rim;
  if (rho > 0.0) {
    rim = Vec3(r0 * x.x() / rho, r0 * x.y() / rho, w.z);
  } else {
    rim = Vec3(r0, 0.0, w.z);
  }
  const Vec3 d = x - rim;
  const double dist2 = d.squaredNorm();
  if (dist2 >= r * r) return false;
  const double dist = std::sqrt(dist2);
  if (dist == 0.0) {  // centre exactly on the rim: push it up, out of the plate
    n = Vec3(0.0, 0.0, 1.0);
  } else {
    n = d / dist;
  }
  delta = r - dist;
  return true;
}

}  // namespace hopper::walls
