// Reading whole text files and cutting them into lines and fields, for the tests.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace hopper::test {

// The whole content of a file ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The fields of `s` between separators; a trailing separator gives a last, empty field.
inline std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(s);
  while (std::getline(in, field, sep)) out.push_back(field);
  if (!s.empty() && s.back() == sep) out.push_back("");
  return out;
}

// The lines of a text, without their newlines; `complete` says whether it ends with one.
inline std::vector<std::string> lines_of(const std::string& text, bool* complete = nullptr) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  if (complete) *complete = text.empty() || text.back() == '\n';
  return lines;
}

}  // namespace hopper::test
