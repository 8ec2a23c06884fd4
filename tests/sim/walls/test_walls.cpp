// sim/walls/: Wall::near, the candidates kept between list builds, covers every contact that
// Wall::touch finds after a move of up to half the skin, for each wall type (random particles
// near each wall); and what touch reports is a contact (a unit normal, an overlap in (0, r] for a
// centre on the particles' side).
#include <gtest/gtest.h>

#include <cmath>

#include "sim/sources.hpp"
#include "sim/walls/wall.hpp"

namespace hopper {
namespace {

WallDef plane_def() {
  WallDef d;
  d.type = WallType::Plane;
  d.point = {0.3, -0.2, 1.0};
  d.normal = {0.2, -0.3, 1.0};  // not unit: make_wall normalises
  return d;
}
WallDef cylinder_def() {
  WallDef d;
  d.type = WallType::Cylinder;
  d.radius = 5;
  d.z_min = 0;
  d.z_max = 20;
  return d;
}
WallDef bottom_def() {
  WallDef d;
  d.type = WallType::Bottom;
  d.z = 0;
  d.orifice_radius = 2;
  return d;
}

// A point in a band about the wall: where contacts and near misses happen.
Vec3 near_the_wall(const WallDef& d, Random& rng) {
  const double band = 1.6;
  switch (d.type) {
    case WallType::Plane: {
      const Wall w = make_wall(d);
      const Vec3 t1 = w.plane.normal.unitOrthogonal(), t2 = w.plane.normal.cross(t1);
      return w.plane.point + rng.uniform(-4, 4) * t1 + rng.uniform(-4, 4) * t2 +
             rng.uniform(-band, band) * w.plane.normal;
    }
    case WallType::Cylinder: {
      const double th = rng.uniform(0, 2 * M_PI), rho = d.radius + rng.uniform(-band, band);
      // Also near its ends.
      return Vec3(rho * std::cos(th), rho * std::sin(th), rng.uniform(d.z_min - band, d.z_max + band));
    }
    case WallType::Bottom: {
      // Over the plate, over the hole and across the rim.
      const double th = rng.uniform(0, 2 * M_PI), rho = rng.uniform(0, 2.5 * d.orifice_radius);
      return Vec3(rho * std::cos(th), rho * std::sin(th), d.z + rng.uniform(-band, band));
    }
  }
  return Vec3::Zero();
}

TEST(Walls, NearCoversEveryContactTouchFindsWithinHalfTheSkin) {
  Random rng(11);
  for (const WallDef& d : {plane_def(), cylinder_def(), bottom_def()}) {
    const Wall w = make_wall(d);
    int contacts = 0;
    for (int k = 0; k < 200000; ++k) {
      const Vec3 x = near_the_wall(d, rng);
      const double r = rng.uniform(0.4, 0.5), skin = rng.uniform(0.02, 0.2);
      // A move of at most skin / 2 in a random direction.
      Vec3 dir(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
      if (dir.squaredNorm() == 0) continue;
      const Vec3 moved = x + rng.uniform(0, 0.5 * skin) * dir.normalized();
      for (const bool open : {false, true}) {
        Vec3 n;
        double delta = 0;
        if (!w.touch(moved, r, open, n, delta)) continue;
        ++contacts;
        ASSERT_TRUE(w.near(x, r, skin)) << "wall type " << static_cast<int>(d.type) << " at "
                                        << x.transpose() << " r " << r << " skin " << skin
                                        << " open " << open;
        EXPECT_NEAR(n.norm(), 1.0, 1e-12);
        EXPECT_GT(delta, 0.0);
        // A centre on the particles' side overlaps by at most its radius (one behind a plane or
        // outside the cylinder is a deep overlap, which the force loops report).
        const bool inside =
            d.type == WallType::Plane      ? (moved - w.plane.point).dot(w.plane.normal) >= 0
            : d.type == WallType::Cylinder ? std::hypot(moved.x(), moved.y()) <= d.radius
                                           : true;
        if (inside) {
          EXPECT_LE(delta, r);
        }
      }
    }
    EXPECT_GT(contacts, 20000) << "wall type " << static_cast<int>(d.type);
  }
}

// The open bottom: a sphere over the hole meets the rim edge, with the normal from the rim
// point to the centre; on the plate, the plane's.
TEST(Walls, OpenBottomHasItsRimEdge) {
  const Wall w = make_wall(bottom_def());
  Vec3 n;
  double delta = 0;
  // Centre 0.3 inside the hole, 0.2 above the plate: distance to the rim sqrt(0.13).
  ASSERT_TRUE(w.touch(Vec3(1.7, 0, 0.2), 0.5, true, n, delta));
  EXPECT_NEAR(delta, 0.5 - std::sqrt(0.13), 1e-12);
  EXPECT_LT((n - Vec3(-0.3, 0, 0.2) / std::sqrt(0.13)).norm(), 1e-12);
  // Closed, the same sphere rests on the plug.
  ASSERT_TRUE(w.touch(Vec3(1.7, 0, 0.2), 0.5, false, n, delta));
  EXPECT_EQ(n, Vec3(0, 0, 1));
  EXPECT_NEAR(delta, 0.3, 1e-12);
  // Far inside the hole: nothing.
  EXPECT_FALSE(w.touch(Vec3(0.5, 0.5, 0.1), 0.5, true, n, delta));
}

}  // namespace
}  // namespace hopper
