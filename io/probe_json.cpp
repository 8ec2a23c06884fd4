#include "io/probe_json.hpp"

namespace hopper {

nlohmann::json probe_json(double r, double z, const FieldPointSeries& p) {
  using nlohmann::json;
  static const char* const kAxes[] = {"r", "theta", "z"};
  json vector = json::array(), tensor = json::array();
  for (const char* i : kAxes) {
    vector.push_back(i);
    json row = json::array();
    for (const char* j : kAxes) row.push_back(std::string(i) + j);
    tensor.push_back(std::move(row));
  }
  json frames = json::array();
  for (const FieldPointFrame& f : p.frames) {
    json j = {{"key", f.info.key},
              {"time", f.info.time},
              {"discharge_time", f.info.discharge_time},
              {"requested_time", f.info.requested_time},
              {"complete", f.info.complete}};
    for (const FieldPointValues& v : f.fields) {
      const std::vector<double>& x = v.values;
      if (x.size() == 1) {
        j[v.name] = x[0];
      } else if (x.size() == 3) {
        j[v.name] = x;
      } else {
        j[v.name] = {{x[0], x[1], x[2]}, {x[3], x[4], x[5]}, {x[6], x[7], x[8]}};
      }
    }
    frames.push_back(std::move(j));
  }
  return {{"r", r},
          {"z", z},
          {"grid_r", p.r},
          {"grid_z", p.z},
          {"grid_index", {{"r", p.ir}, {"z", p.iz}}},
          {"basis", "cylindrical"},
          {"components", {{"vector", vector}, {"tensor", tensor}}},
          {"frames", frames}};
}

}  // namespace hopper
