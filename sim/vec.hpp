// The vector type of the engine: Eigen's fixed-size 3-vector (three contiguous doubles).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hopper {
using Vec3 = Eigen::Vector3d;
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
}  // namespace hopper
