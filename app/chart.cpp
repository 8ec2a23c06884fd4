// `hopper chart` (app/chart.hpp).
#include "app/chart.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "render/run_renders.hpp"

namespace hopper {

namespace {

const nlohmann::json& member(const nlohmann::json& j, const char* key, const std::string& path,
                             nlohmann::json::value_t type) {
  const std::string where = path.empty() ? key : path + "." + key;
  if (!j.is_object() || !j.contains(key)) throw std::invalid_argument(where + ": missing");
  const nlohmann::json& m = j.at(key);
  if (m.type() != type) throw std::invalid_argument(where + ": wrong type");
  return m;
}

std::string text(const nlohmann::json& j, const char* key, const std::string& path) {
  if (!j.contains(key)) return "";
  return member(j, key, path, nlohmann::json::value_t::string).get<std::string>();
}

// Numbers, null as NaN (a point left out).
std::vector<double> numbers(const nlohmann::json& j, const char* key, const std::string& path) {
  const nlohmann::json& a = member(j, key, path, nlohmann::json::value_t::array);
  std::vector<double> out;
  out.reserve(a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (a[k].is_null()) {
      out.push_back(std::numeric_limits<double>::quiet_NaN());
    } else if (a[k].is_number()) {
      out.push_back(a[k].get<double>());
    } else {
      throw std::invalid_argument(path + "." + key + "." + std::to_string(k) + ": not a number");
    }
  }
  return out;
}

}  // namespace

LineChartInput line_chart_from_json(const nlohmann::json& spec) {
  if (!spec.is_object()) throw std::invalid_argument("the chart spec is not a JSON object");
  LineChartInput in;
  in.title = text(spec, "title", "");
  const nlohmann::json& panels = member(spec, "panels", "", nlohmann::json::value_t::array);
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const std::string path = "panels." + std::to_string(k);
    const nlohmann::json& pj = panels[k];
    if (!pj.is_object()) throw std::invalid_argument(path + ": not an object");
    LinePanel p;
    p.title = text(pj, "title", path);
    p.x_title = text(pj, "x_title", path);
    p.y_title = text(pj, "y_title", path);
    if (pj.contains("x_range")) {
      const std::vector<double> r = numbers(pj, "x_range", path);
      if (r.size() != 2 || !(r[0] < r[1])) {
        throw std::invalid_argument(path + ".x_range: not [min, max] with min < max");
      }
      p.x_min = r[0];
      p.x_max = r[1];
    }
    const nlohmann::json& series = member(pj, "series", path, nlohmann::json::value_t::array);
    for (std::size_t s = 0; s < series.size(); ++s) {
      const std::string spath = path + ".series." + std::to_string(s);
      LineSeries ls{text(series[s], "name", spath), numbers(series[s], "x", spath),
                    numbers(series[s], "y", spath)};
      if (ls.x.size() != ls.y.size()) {
        throw std::invalid_argument(spath + ": x and y differ in length");
      }
      p.series.push_back(std::move(ls));
    }
    in.panels.push_back(std::move(p));
  }
  if (in.panels.empty()) throw std::invalid_argument("panels: empty");
  return in;
}

void draw_chart_file(const std::string& spec_path, const std::string& png_path, int width,
                     int height) {
  std::ifstream f(spec_path);
  if (!f) throw std::runtime_error("cannot read " + spec_path);
  nlohmann::json spec;
  try {
    f >> spec;
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(spec_path + ": not JSON (" + e.what() + ")");
  }
  const LineChartInput in = line_chart_from_json(spec);
  ImageOptions opt;
  opt.width = width;
  opt.height = height;
  Image img;
  try {
    img = render_line_chart(in, opt);
  } catch (const RenderInputError& e) {
    throw std::invalid_argument(e.what());
  }
  write_png(img, png_path);
}

}  // namespace hopper
