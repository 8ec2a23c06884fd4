// `hopper chart SPEC.json --out FILE.png [--width W] [--height H]`: a line chart of one or more
// panels (render_line_chart, render/images.hpp) from a JSON file, so that a script can draw its
// curves with the project's own renderer (docs/paper/reproduce.sh draws the paper's Figs. 5-6
// with it). The file:
//
//   {"title": "...",
//    "panels": [{"title": "(a) ...", "x_title": "t", "y_title": "v_z",
//                "x_range": [0, 240],                       (optional)
//                "series": [{"name": "L_t = 1", "x": [...], "y": [...]}, ...]}, ...]}
//
// null in x or y is a point left out (as Python's json writes NaN as NaN, which is not JSON,
// a writer should put null there).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "render/images.hpp"

namespace hopper {

// The chart a spec describes. Throws std::invalid_argument naming the key path
// ("panels.1.series.0.y") of a missing or mistyped member.
LineChartInput line_chart_from_json(const nlohmann::json& spec);

// Reads SPEC.json, draws it at width x height and writes the PNG (write_png). Throws
// std::invalid_argument for a bad spec (also one render_line_chart refuses), std::runtime_error
// for a file that cannot be read or written.
void draw_chart_file(const std::string& spec_path, const std::string& png_path, int width,
                     int height);

}  // namespace hopper
