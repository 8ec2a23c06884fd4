// `hopper probe RUN_DIR --r R --z Z` and GET /api/runs/{id}/probe?r=R&z=Z (SPEC.md): the fields
// at the grid point nearest (R, Z) for every frame of RUN_DIR/fields.h5, as JSON
// (io/probe_json.hpp). Only that point of each frame is read (io/fields_h5.hpp,
// read_field_point).
//
// The point must lie on the grid: within half a spacing of its extent in r and in z (so that
// the nearest grid point is at most half a spacing away in each). A run whose averaging has
// not written a frame yet has a fields.h5 with no frames: the answer lists none.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "scene/failure.hpp"

namespace hopper {

// r or z is not a number or lies outside the grid (invalid input: exit 2, HTTP 400). what()
// begins with the parameter's name.
struct ProbeParameterError : Failure {
  ProbeParameterError(const std::string& name, const std::string& why)
      : Failure(FailureKind::InvalidInput, name + ": " + why), parameter(name) {}
  std::string parameter;
};

// The run directory has no fields.h5 (exit 1; the service answers 404).
struct ProbeNoFields : Failure {
  explicit ProbeNoFields(const std::string& what) : Failure(FailureKind::InputOutput, what) {}
};

// A coordinate given as text ("2.5"): a finite number, else ProbeParameterError naming it.
double parse_probe_coordinate(const std::string& parameter, const std::string& text);

// Throws ProbeNoFields, ProbeParameterError, or std::runtime_error for a file that cannot be
// read.
nlohmann::json probe_run(const std::string& run_dir, double r, double z);

}  // namespace hopper
