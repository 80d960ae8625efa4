#include "core/numeric_table.h"

#include <charconv>
#include <cmath>
#include <fstream>

#include <fmt/format.h>

#include "core/config_schema.h"

namespace cubreach::files {

TableError::TableError(std::string source, int line, int column, const std::string& message)
    : std::runtime_error(fmt::format("{}:{}:{}: {}", source, line, column, message)),
      source_(std::move(source)),
      line_(line),
      column_(column) {}

namespace {
bool IsSeparator(char c) { return c == ' ' || c == '\t' || c == ',' || c == '\r'; }
}  // namespace

NumericTable ParseNumericTable(std::istream& in, const std::string& source,
                               const TableOptions& options) {
  NumericTable table;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    std::size_t pos = 0;
    while (pos < line.size() && IsSeparator(line[pos])) ++pos;
    if (pos == line.size() || line[pos] == '#' || line[pos] == '%') continue;
    if (const std::size_t nul = line.find('\0'); nul != std::string::npos) {
      throw TableError(source, line_number, static_cast<int>(nul) + 1,
                       "a NUL byte (the input is not text)");
    }
    int cols = 0;
    while (pos < line.size()) {
      const std::size_t start = pos;
      while (pos < line.size() && !IsSeparator(line[pos])) ++pos;
      const int column = static_cast<int>(start) + 1;
      const char* first = line.data() + start;
      const char* last = line.data() + pos;
      if (*first == '+') ++first;
      double value = 0.0;
      const auto [ptr, ec] = std::from_chars(first, last, value);
      const std::string field = config::Excerpt(std::string_view(line).substr(start, pos - start));
      if (ec == std::errc::result_out_of_range) {
        throw TableError(source, line_number, column, fmt::format("'{}' is out of range", field));
      }
      if (ec != std::errc() || ptr != last) {
        throw TableError(source, line_number, column, fmt::format("'{}' is not a number", field));
      }
      if (!std::isfinite(value)) {
        throw TableError(source, line_number, column,
                         fmt::format("'{}' is not a finite number", field));
      }
      table.values.push_back(value);
      ++cols;
      while (pos < line.size() && IsSeparator(line[pos])) ++pos;
    }
    const int end_column = static_cast<int>(line.size()) + 1;
    if (options.exact_cols > 0 && cols != options.exact_cols) {
      throw TableError(source, line_number, end_column,
                       fmt::format("row has {} columns, expected {}", cols, options.exact_cols));
    }
    if (cols < options.min_cols) {
      throw TableError(source, line_number, end_column,
                       fmt::format("row has {} columns, expected at least {}", cols,
                                   options.min_cols));
    }
    if (table.num_rows > 0 && cols != table.num_cols) {
      throw TableError(source, line_number, end_column,
                       fmt::format("row has {} columns, but line {} has {}", cols,
                                   table.source_lines.front(), table.num_cols));
    }
    table.num_cols = cols;
    table.source_lines.push_back(line_number);
    ++table.num_rows;
  }
  if (in.bad()) throw TableError(source, line_number, 0, "read error");
  if (table.num_rows == 0 && !options.allow_empty) {
    throw TableError(source, line_number, 0, "no data rows");
  }
  return table;
}

NumericTable ReadNumericTable(const std::filesystem::path& path, const TableOptions& options) {
  std::ifstream in(path);
  if (!in) throw TableError(path.string(), 0, 0, "cannot open the file for reading");
  return ParseNumericTable(in, path.string(), options);
}

}  // namespace cubreach::files
