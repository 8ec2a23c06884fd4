// JSON text for answers and messages that may hold what a client sent: bytes that are not
// UTF-8 (a URL path, a --set value) are replaced by U+FFFD instead of making
// nlohmann::json::dump throw (found by fuzz/fuzz_http: a 404 for such a path ended the service).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace hopper {

inline std::string json_text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// A string as a JSON string literal, for a message ("no run \"...\"").
inline std::string quoted(const std::string& s) { return json_text(nlohmann::json(s)); }

}  // namespace hopper
