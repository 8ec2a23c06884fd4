#include "app/cli.hpp"

#include <algorithm>

namespace hopper {

std::string Args::get(const std::string& f, const std::string& def) const {
  auto it = flags.find(f);
  return it == flags.end() ? def : it->second;
}

long long Args::get_int(const std::string& f, long long def) const {
  auto it = flags.find(f);
  if (it == flags.end()) return def;
  try {
    std::size_t used = 0;
    const long long v = std::stoll(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument("trailing");
    return v;
  } catch (const std::exception&) {
    throw UsageError("--" + f + " takes a whole number, got '" + it->second + "'");
  }
}

std::vector<std::string> Args::all(const std::string& f) const {
  auto it = repeated.find(f);
  return it == repeated.end() ? std::vector<std::string>{} : it->second;
}

Args parse_args(int argc, char** argv, const std::vector<std::string>& valued,
                const std::vector<std::string>& switches) {
  Args a;
  if (argc >= 2) a.command = argv[1];
  for (int k = 2; k < argc; ++k) {
    std::string w = argv[k];
    if (w.rfind("--", 0) != 0) {
      a.positional.push_back(w);
      continue;
    }
    std::string name = w.substr(2), value;
    const auto eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const bool is_valued = name == "set" || std::count(valued.begin(), valued.end(), name) > 0;
    const bool is_switch = std::count(switches.begin(), switches.end(), name) > 0;
    if (!is_valued && !is_switch) throw UsageError("unknown option --" + name);
    if (is_valued && !inline_value) {
      if (k + 1 >= argc) throw UsageError("--" + name + " needs a value");
      value = argv[++k];
    }
    if (name == "set") {
      a.sets.push_back(value);
    } else {
      a.flags[name] = value;
      if (is_valued) a.repeated[name].push_back(value);
    }
  }
  return a;
}

}  // namespace hopper
