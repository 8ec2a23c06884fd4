// A copy of the simulation state at one instant, handed to output writers and (later) to the
// averaging thread. Taking a snapshot only reads the simulation: it never changes it.
#pragma once

#include "sim/vec.hpp"
#include <cstdint>
#include <vector>

namespace hopper {

struct ContactRecord {
  std::int64_t i = 0;   // particle id
  std::int64_t j = -1;  // particle id, or -1 for a wall
  int wall = -1;        // wall index when j == -1
  Eigen::Vector3d force{0, 0, 0};         // total contact force on i [m g]
  Eigen::Vector3d normal_force{0, 0, 0};  // its normal part (elastic + damping) [m g]
  Eigen::Vector3d torque_i{0, 0, 0};      // torque on i about its centre [m g d]
  Eigen::Vector3d torque_j{0, 0, 0};      // torque on j about its centre (0 for a wall) [m g d]
  Eigen::Vector3d point{0, 0, 0};         // contact point [d]
};

struct Snapshot {
  double time = 0;            // since the start [sqrt(d/g)]
  double discharge_time = 0;  // since the orifice opened (since the start before that)
  std::int64_t step = 0;
  std::vector<std::int64_t> id;
  std::vector<double> radius;                   // [d]
  std::vector<Eigen::Vector3d> position;        // [d]
  std::vector<Eigen::Vector3d> velocity;        // [sqrt(g d)]
  std::vector<Eigen::Vector3d> angular_velocity;  // [1/sqrt(d/g)]
  bool has_contacts = false;
  std::vector<ContactRecord> contacts;
};

}  // namespace hopper
