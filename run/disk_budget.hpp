// What a run may put on the disk (the service's --max-output-bytes and --min-free-bytes): a run
// whose directory grows past its budget, or whose disk has less free space than the margin,
// is stopped as failed (input/output) with a message that says which, before the disk is full.
// run_scene looks every `period` wall seconds (RunOptions::disk_check_period); between two looks
// a run writes at most what it writes in that time, which the margin is meant to cover.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

namespace hopper {

struct DiskLimits {
  std::uint64_t max_output_bytes = 0;  // the run directory's budget [bytes]; 0: none
  std::uint64_t min_free_bytes = 0;    // free space the disk must keep [bytes]; 0: none
  // The free space of the disk holding `dir` [bytes]; by default std::filesystem::space's
  // `available` (a test replaces it).
  std::function<std::uint64_t(const std::string& dir)> free_space;
};

// The bytes of every regular file below `dir` (0 for a missing directory; files that vanish
// while it counts are skipped).
std::uint64_t directory_bytes(const std::string& dir);
// std::filesystem::space(dir).available, or nullopt when it cannot be asked.
std::optional<std::uint64_t> free_bytes(const std::string& dir);

// Why `dir` may not grow any more under `limits`, or nullopt: the budget first, then the free
// space.
std::optional<std::string> disk_problem(const std::string& dir, const DiskLimits& limits);

// "1.23 GB", "456 kB": bytes for a message.
std::string format_bytes(double bytes);

}  // namespace hopper
