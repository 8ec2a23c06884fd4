// Command-line words: `hopper COMMAND [POSITIONAL...] [--flag VALUE]...` (SPEC.md).
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace hopper {

struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct Args {
  std::string command;
  std::vector<std::string> positional;
  std::vector<std::string> sets;              // every --set, in order
  std::map<std::string, std::string> flags;   // the other --flag VALUE (or "" for switches)
  // Every value of each valued flag, in order (a flag given twice: flags holds the last).
  std::map<std::string, std::vector<std::string>> repeated;

  bool has(const std::string& f) const { return flags.count(f) != 0; }
  std::string get(const std::string& f, const std::string& def) const;
  long long get_int(const std::string& f, long long def) const;
  // Every value given to --f, in order ({} when absent).
  std::vector<std::string> all(const std::string& f) const;
};

// `switches` are flags that take no value. Unknown flags are refused with UsageError.
Args parse_args(int argc, char** argv, const std::vector<std::string>& valued,
                const std::vector<std::string>& switches);

}  // namespace hopper
