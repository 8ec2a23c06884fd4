// A plane wall: a point p on it and the unit normal n towards the side the particles are on.
// A sphere of radius r at x touches it when its distance s = (x - p) . n is below r.
#pragma once

#include "sim/vec.hpp"

namespace hopper::walls {

struct Plane {
  Vec3 point;
  Vec3 normal;  // unit
};

// On contact, sets n (from the wall to the centre) and the overlap; returns whether touching.
inline bool touch(const Plane& w, const Vec3& x, double r, Vec3& n, double& delta) {
  const double s = (x - w.point).dot(w.normal);
  if (s >= r) return false;
  n = w.normal;
  delta = r - s;
  return true;
}

}  // namespace hopper::walls
