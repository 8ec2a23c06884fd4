// The VTK XML files of a run directory (SPEC.md): particles_T.vtu, contacts_T.vtu,
// fields_T.vtu (binary, zlib-compressed, written by VTK's XML writers), and one ParaView
// collection per kind (particles.pvd, contacts.pvd, fields.pvd) listing every such file with
// its discharge time. Each file is written under a temporary name and renamed into place.
#pragma once

#include <string>
#include <vector>

#include "analysis/fields.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// Points with the point arrays radius, velocity, angular_velocity, id (int64), one vertex cell
// each; field data TimeValue (time) and discharge_time.
void write_particles_vtu(const Snapshot& s, const std::string& path);
// A line per contact record, from the centre of i to the centre of j (to the contact point for
// a wall), with the cell arrays normal_force, force (on i), torque_i, torque_j, point, i, j
// (int64, j = -1 for a wall) and wall. Throws RenderInputError when the snapshot has no
// contacts.
void write_contacts_vtu(const Snapshot& s, const std::string& path);
// The r-z half-plane: a point (r, 0, z) per grid node (index iz * nr + ir, as fields.h5), quads
// between them, and each array of the frame under its fields.h5 name (1, 3 or 9 components).
void write_fields_vtu(const FieldFrame& f, const std::string& path);

// RUN_DIR/WHAT.pvd listing every RUN_DIR/WHAT_T.vtu by T, ascending; what = "particles",
// "contacts" or "fields". Returns the .pvd's path.
std::string update_pvd(const std::string& run_dir, const std::string& what);

}  // namespace hopper
