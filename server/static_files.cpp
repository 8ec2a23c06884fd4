#include "server/static_files.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

namespace hopper::server {

namespace {

struct Entry {
  const char* path;  // as requested
  const char* file;  // in web_dir
  const char* type;
};

constexpr Entry kFiles[] = {
    {"/", "index.html", "text/html; charset=utf-8"},
    {"/index.html", "index.html", "text/html; charset=utf-8"},
    {"/app.js", "app.js", "text/javascript; charset=utf-8"},
    {"/style.css", "style.css", "text/css; charset=utf-8"},
    {"/plots.js", "plots.js", "text/javascript; charset=utf-8"},
    {"/auth.js", "auth.js", "text/javascript; charset=utf-8"},
    // uPlot, installed from npm into web_static/node_modules by scripts/setup.sh (package.json).
    {"/vendor/uPlot.iife.min.js", "node_modules/uplot/dist/uPlot.iife.min.js",
     "text/javascript; charset=utf-8"},
    {"/vendor/uPlot.min.css", "node_modules/uplot/dist/uPlot.min.css", "text/css; charset=utf-8"},
};

}  // namespace

std::optional<StaticFile> read_static_file(const std::string& web_dir,
                                           const std::string& request_path) {
  for (const Entry& e : kFiles) {
    if (request_path != e.path) continue;
    std::ifstream in(std::filesystem::path(web_dir) / e.file, std::ios::binary);
    if (!in) return std::nullopt;
    std::ostringstream s;
    s << in.rdbuf();
    return StaticFile{s.str(), e.type};
  }
  return std::nullopt;
}

}  // namespace hopper::server
