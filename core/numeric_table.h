#pragma once

/// @file
/// Reading whitespace- or comma-separated tables of numbers (training data, point lists),
/// with errors that name the file, line and column.

#include <filesystem>
#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

namespace cubreach::files {

/// A malformed table: `what()` reads "FILE:LINE:COLUMN: MESSAGE".
class TableError : public std::runtime_error {
 public:
  TableError(std::string source, int line, int column, const std::string& message);
  const std::string& source() const { return source_; }
  int line() const { return line_; }
  int column() const { return column_; }

 private:
  std::string source_;
  int line_;
  int column_;
};

/// A dense row-major table of finite numbers.
struct NumericTable {
  int num_rows{0};
  int num_cols{0};
  std::vector<double> values;  ///< num_rows × num_cols, row-major
  std::vector<int> source_lines;  ///< the 1-based line each row came from
  double at(int row, int col) const {
    return values[static_cast<std::size_t>(row) * static_cast<std::size_t>(num_cols) +
                  static_cast<std::size_t>(col)];
  }
};

struct TableOptions {
  int min_cols{1};   ///< a row with fewer columns is an error
  int exact_cols{0};  ///< when > 0, every row must have exactly this many columns
  bool allow_empty{false};
};

/// Parses a table. Blank lines and lines starting with '#' or '%' are skipped; fields are
/// separated by spaces, tabs or commas. NaN, Inf, junk and rows of different lengths are
/// errors naming `source`, line and column.
NumericTable ParseNumericTable(std::istream& in, const std::string& source,
                               const TableOptions& options = {});
NumericTable ReadNumericTable(const std::filesystem::path& path, const TableOptions& options = {});

}  // namespace cubreach::files
