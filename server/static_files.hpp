// The dashboard's files (web_static/): a fixed list of names, so no request path is ever joined
// to the directory. Read at each request, so an edit shows without a rebuild. The charting
// library (uPlot) is served from web_static/node_modules, where scripts/setup.sh installs it
// with npm from web_static/package-lock.json.
#pragma once

#include <optional>
#include <string>

namespace hopper::server {

struct StaticFile {
  std::string content;
  std::string content_type;
};

// The file for a request path ("/" is index.html), or nothing for a path not on the list or a
// file that cannot be read.
std::optional<StaticFile> read_static_file(const std::string& web_dir,
                                           const std::string& request_path);

}  // namespace hopper::server
