#include "server/run_id.hpp"

#include <chrono>
#include <cstdio>
#include <random>

namespace hopper::server {

std::string new_run_id() {
  static thread_local std::mt19937 rng{std::random_device{}()};
  const auto seconds = std::chrono::duration_cast<std::chrono::seconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
  const unsigned stamp = static_cast<unsigned>(seconds & 0xffffffffLL);
  const unsigned random = std::uniform_int_distribution<unsigned>(0, 0xffff)(rng);
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x%04x", stamp, random);
  return buf;
}

bool is_run_id(std::string_view id) {
  if (id.size() != 12) return false;
  for (const char c : id) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

}  // namespace hopper::server
