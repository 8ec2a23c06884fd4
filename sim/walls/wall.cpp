#include "sim/walls/wall.hpp"

namespace hopper {

Wall make_wall(const WallDef& def) {
  Wall w;
  w.type = def.type;
  w.friction = def.friction;
  const Vec3 n(def.normal[0], def.normal[1], def.normal[2]);
  w.plane = {Vec3(def.point[0], def.point[1], def.point[2]), n.normalized()};
  w.cylinder = {def.radius, def.z_min, def.z_max};
  w.bottom = {def.z, def.orifice_radius};
  return w;
}

}  // namespace hopper
