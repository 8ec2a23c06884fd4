#include "run/disk_budget.hpp"

#include <cstdio>
#include <filesystem>
#include <system_error>

namespace hopper {

namespace fs = std::filesystem;

std::uint64_t directory_bytes(const std::string& dir) {
  std::uint64_t total = 0;
  std::error_code ec;
  fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec);
  if (ec) return 0;
  for (const fs::recursive_directory_iterator end; it != end; it.increment(ec)) {
    if (ec) break;
    std::error_code fe;
    if (!it->is_regular_file(fe) || fe) continue;
    const std::uintmax_t n = it->file_size(fe);
    if (!fe) total += n;
  }
  return total;
}

std::optional<std::uint64_t> free_bytes(const std::string& dir) {
  std::error_code ec;
  const fs::space_info s = fs::space(dir, ec);
  if (ec) return std::nullopt;
  return static_cast<std::uint64_t>(s.available);
}

std::string format_bytes(double bytes) {
  const char* units[] = {"B", "kB", "MB", "GB", "TB", "PB"};
  int u = 0;
  while (bytes >= 1000 && u < 5) {
    bytes /= 1000;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.3g %s", bytes, units[u]);
  return buf;
}

std::optional<std::string> disk_problem(const std::string& dir, const DiskLimits& limits) {
  if (limits.max_output_bytes > 0) {
    const std::uint64_t used = directory_bytes(dir);
    if (used > limits.max_output_bytes) {
      return "output budget exceeded: the run directory holds " + format_bytes(double(used)) +
             " (" + std::to_string(used) + " bytes), more than its budget of " +
             format_bytes(double(limits.max_output_bytes)) + " (hopper serve --max-output-bytes)";
    }
  }
  if (limits.min_free_bytes > 0) {
    const std::optional<std::uint64_t> free =
        limits.free_space ? std::optional<std::uint64_t>(limits.free_space(dir)) : free_bytes(dir);
    if (free && *free < limits.min_free_bytes) {
      return "disk space short: " + format_bytes(double(*free)) + " free on the disk of " + dir +
             ", less than the margin of " + format_bytes(double(limits.min_free_bytes)) +
             " the service keeps (hopper serve --min-free-bytes)";
    }
  }
  return std::nullopt;
}

}  // namespace hopper
