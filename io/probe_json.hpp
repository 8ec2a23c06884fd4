// The JSON of `hopper probe` and GET /api/runs/{id}/probe (SPEC.md): the fields at one grid
// point for every stored frame.
//
//   {"r": R, "z": Z,                       the point asked for [d]
//    "grid_r", "grid_z",                   the grid point taken: the nearest [d]
//    "grid_index": {"r": ir, "z": iz},
//    "basis": "cylindrical", "components": {"vector": ["r", "theta", "z"],
//                                           "tensor": [["rr", "rtheta", "rz"], ...]},
//    "frames": [{"key", "time", "discharge_time", "requested_time", "complete",
//                "density": rho,                           [pi rho_p / 6]
//                "velocity": [u_r, u_theta, u_z],          [sqrt(g d)]
//                "angular_velocity", "spin_supply": [r, theta, z],
//                "stress": [[T_rr, T_rtheta, T_rz], [T_thetar, ...], [T_zr, T_ztheta, T_zz]],
//                "stress_kinetic", "stress_contact", "stress_wall", "couple_stress", ...}]}
//
// A frame holds the datasets its fields.h5 frame holds (averaging.fields), under the same names
// and in the same units (analysis/fields.hpp): tensors as rows, row i and column j the
// components (i, j) of the basis (r, theta, z) as stored, stress tension positive.
#pragma once

#include <nlohmann/json.hpp>

#include "io/fields_h5.hpp"

namespace hopper {

nlohmann::json probe_json(double r, double z, const FieldPointSeries& point);

}  // namespace hopper
