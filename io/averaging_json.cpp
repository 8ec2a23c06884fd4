#include "io/averaging_json.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "io/scene_json.hpp"

namespace hopper {
namespace {

using nlohmann::json;

std::string key(const std::string& sub) { return "averaging." + sub; }

const json* find(const json& j, const char* name) {
  const auto it = j.find(name);
  return it == j.end() || it->is_null() ? nullptr : &*it;
}

double number(const json& j, const char* name, const std::string& path, double def, double min,
              bool min_open) {
  const json* v = find(j, name);
  if (v == nullptr) return def;
  if (!v->is_number()) throw SceneError(path, std::string("must be a number, got ") + v->dump());
  const double x = v->get<double>();
  if (!std::isfinite(x) || x < min || (min_open && x == min)) {
    throw SceneError(path, std::string("must be ") + (min_open ? "> " : ">= ") +
                               std::to_string(min) + ", got " + v->dump());
  }
  return x;
}

double any_number(const json& j, const char* name, const std::string& path, double def) {
  return number(j, name, path, def, -INFINITY, false);
}

}  // namespace

const json& averaging_json(const json& resolved) {
  static const json empty = json::object();
  const auto it = resolved.find("averaging");
  return it == resolved.end() ? empty : *it;
}

AveragingSettings averaging_from_json(const json& a) {
  AveragingSettings s;
  if (!a.is_object()) throw SceneError("averaging", "must be an object, got " + a.dump());
  if (const json* k = find(a, "kernel")) {
    if (!k->is_string()) throw SceneError(key("kernel"), "must be a string, got " + k->dump());
    try {
      s.kernel = kernel_from_name(k->get<std::string>());
    } catch (const std::invalid_argument&) {
      throw SceneError(
          key("kernel"),
          "must be one of \"sb\", \"gaussian\", \"lucy\", \"heaviside\", got " + k->dump());
    }
  }
  s.spatial_width = number(a, "spatial_width", key("spatial_width"), s.spatial_width, 0, true);
  s.temporal_width = number(a, "temporal_width", key("temporal_width"), s.temporal_width, 0, false);
  s.sample_interval =
      number(a, "sample_interval", key("sample_interval"), s.sample_interval, 0, true);
  if (const json* g = find(a, "grid")) {
    if (!g->is_object()) throw SceneError(key("grid"), "must be an object, got " + g->dump());
    s.grid.r_max = number(*g, "r_max", key("grid.r_max"), s.grid.r_max, 0, true);
    s.grid.z_min = any_number(*g, "z_min", key("grid.z_min"), s.grid.z_min);
    s.grid.z_max = any_number(*g, "z_max", key("grid.z_max"), s.grid.z_max);
    s.grid.spacing = number(*g, "spacing", key("grid.spacing"), s.grid.spacing, 0, true);
    if (!(s.grid.z_max > s.grid.z_min)) {
      throw SceneError(key("grid.z_max"), "must be > z_min (" + std::to_string(s.grid.z_min) +
                                              "), got " + std::to_string(s.grid.z_max));
    }
  }
  if (const json* n = find(a, "azimuthal_samples")) {
    if (!n->is_number_integer() || n->get<long long>() < 1 || n->get<long long>() > 1'000'000'000) {
      throw SceneError(key("azimuthal_samples"), "must be a whole number >= 1, got " + n->dump());
    }
    s.azimuthal_samples = n->get<int>();
  }
  if (const json* b = find(a, "symmetric_two_point")) {
    if (!b->is_boolean()) {
      throw SceneError(key("symmetric_two_point"), "must be true or false, got " + b->dump());
    }
    s.symmetric_two_point = b->get<bool>();
  }
  if (const json* f = find(a, "fields")) {
    if (!f->is_array()) throw SceneError(key("fields"), "must be an array, got " + f->dump());
    s.fields = FieldSelection{false, false, false, false, false, false};
    for (std::size_t k = 0; k < f->size(); ++k) {
      const json& name = (*f)[k];
      const std::string at = key("fields." + std::to_string(k));
      const std::string n = name.is_string() ? name.get<std::string>() : "";
      bool FieldSelection::*flag = n == "density"            ? &FieldSelection::density
                                   : n == "velocity"         ? &FieldSelection::velocity
                                   : n == "angular_velocity" ? &FieldSelection::angular_velocity
                                   : n == "stress"           ? &FieldSelection::stress
                                   : n == "couple_stress"    ? &FieldSelection::couple_stress
                                   : n == "spin_supply"      ? &FieldSelection::spin_supply
                                                             : nullptr;
      if (flag == nullptr) {
        throw SceneError(at,
                         "must be one of \"density\", \"velocity\", \"angular_velocity\", "
                         "\"stress\", \"couple_stress\", \"spin_supply\", got " +
                             name.dump());
      }
      s.fields.*flag = true;
    }
  }
  return s;
}

std::vector<double> averaging_times(const json& a) {
  std::vector<double> times;
  const json* t = a.is_object() ? find(a, "times") : nullptr;
  if (t == nullptr) return times;
  if (!t->is_array()) throw SceneError(key("times"), "must be an array, got " + t->dump());
  for (std::size_t k = 0; k < t->size(); ++k) {
    const json& v = (*t)[k];
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0) {
      throw SceneError(key("times." + std::to_string(k)), "must be a number >= 0, got " + v.dump());
    }
    times.push_back(v.get<double>());
  }
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  return times;
}

}  // namespace hopper
