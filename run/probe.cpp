#include "run/probe.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "io/fields_h5.hpp"
#include "io/probe_json.hpp"

namespace hopper {
namespace {

std::string number_text(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

// The index of the grid value nearest x, x within half a spacing of the grid's extent.
std::size_t nearest_on_axis(const std::vector<double>& axis, double x, const char* parameter) {
  const double half = axis.size() > 1 ? 0.5 * (axis[1] - axis[0]) : 0.5;
  if (axis.empty() || !(x >= axis.front() - half - 1e-9) || !(x <= axis.back() + half + 1e-9)) {
    throw ProbeParameterError(
        parameter, "must be on the fields grid, " + number_text(axis.empty() ? 0 : axis.front()) +
                       " to " + number_text(axis.empty() ? 0 : axis.back()) +
                       " (half a spacing either side), got " + number_text(x));
  }
  std::size_t best = 0;
  for (std::size_t k = 1; k < axis.size(); ++k) {
    if (std::abs(axis[k] - x) < std::abs(axis[best] - x)) best = k;
  }
  return best;
}

}  // namespace

double parse_probe_coordinate(const std::string& parameter, const std::string& text) {
  char* end = nullptr;
  const double x = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(x)) {
    throw ProbeParameterError(parameter, "must be a number [d], got \"" + text + "\"");
  }
  return x;
}

nlohmann::json probe_run(const std::string& run_dir, double r, double z) {
  namespace fs = std::filesystem;
  const fs::path path = fs::path(run_dir) / "fields.h5";
  if (!fs::exists(path)) {
    throw ProbeNoFields(run_dir +
                        ": no fields.h5 (the run computes no fields: its scene has no "
                        "averaging.times or averaging.every; `hopper average` can make "
                        "them from its snapshots)");
  }
  const FieldsGrid grid = read_fields_grid(path.string());
  const std::size_t ir = nearest_on_axis(grid.r, r, "r");
  const std::size_t iz = nearest_on_axis(grid.z, z, "z");
  return probe_json(r, z, read_field_point(path.string(), ir, iz));
}

}  // namespace hopper
