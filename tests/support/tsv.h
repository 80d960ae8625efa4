#pragma once

/// @file
/// Reads the tab-separated tables with a "# " header of column names that the report and the
/// recorder write (NaN allowed), for tests.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace cubreach::test_support {

struct Tsv {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  /// Index of column `name`; throws when there is none.
  std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      if (columns[i] == name) return i;
    }
    throw std::out_of_range("no column " + name);
  }
};

inline Tsv ReadTsv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  Tsv t;
  std::string line;
  if (!std::getline(in, line) || line.rfind("# ", 0) != 0) {
    throw std::runtime_error(path.string() + ": no \"# \" header");
  }
  std::istringstream header(line.substr(2));
  for (std::string w; header >> w;) t.columns.push_back(w);
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<double> row;
    std::size_t begin = 0;
    while (begin <= line.size()) {
      std::size_t end = line.find('\t', begin);
      if (end == std::string::npos) end = line.size();
      const std::string field = line.substr(begin, end - begin);
      char* stop = nullptr;
      row.push_back(std::strtod(field.c_str(), &stop));
      if (field.empty() || *stop != '\0') {
        throw std::runtime_error(path.string() + ": bad field '" + field + "'");
      }
      begin = end + 1;
    }
    if (row.size() != t.columns.size()) {
      throw std::runtime_error(path.string() + ": a row of " + std::to_string(row.size()) +
                               " fields, not " + std::to_string(t.columns.size()));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

}  // namespace cubreach::test_support
