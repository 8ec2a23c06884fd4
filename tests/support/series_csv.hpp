// series.csv of a run directory read back: the header's column names and the rows' fields.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/support/text_file.hpp"

namespace hopper::test {

struct SeriesCsv {
  std::vector<std::string> header;             // the first line's fields
  std::vector<std::vector<std::string>> rows;  // every later line's fields, as text

  // The first line as it stands in the file.
  std::string header_line() const {
    std::string s;
    for (std::size_t k = 0; k < header.size(); ++k) s += (k > 0 ? "," : "") + header[k];
    return s;
  }
};

// An unreadable or empty file gives no header and no rows; an empty line, a row of no fields.
inline SeriesCsv read_series_csv(const std::filesystem::path& p) {
  SeriesCsv c;
  const std::vector<std::string> lines = lines_of(slurp(p));
  if (lines.empty()) return c;
  c.header = split(lines[0], ',');
  for (std::size_t k = 1; k < lines.size(); ++k) c.rows.push_back(split(lines[k], ','));
  return c;
}

// The index of the column `name` (a test failure, and 0, when there is none).
inline std::size_t column(const SeriesCsv& c, const std::string& name) {
  for (std::size_t k = 0; k < c.header.size(); ++k)
    if (c.header[k] == name) return k;
  ADD_FAILURE() << "no column " << name;
  return 0;
}

// A row's fields as numbers (std::stod: throws on a field that is not one).
inline std::vector<double> numbers(const std::vector<std::string>& row) {
  std::vector<double> out;
  for (const std::string& field : row) out.push_back(std::stod(field));
  return out;
}

// Every row as numbers.
inline std::vector<std::vector<double>> numeric_rows(const SeriesCsv& c) {
  std::vector<std::vector<double>> out;
  for (const auto& row : c.rows) out.push_back(numbers(row));
  return out;
}

}  // namespace hopper::test
