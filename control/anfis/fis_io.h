#pragma once

/// @file
/// MATLAB Fuzzy Logic Toolbox `.fis` text files for Sugeno systems: gbellmf and gaussmf inputs,
/// linear or constant outputs, prod AND and weighted-average defuzzification. Import brings in
/// a model trained in the toolbox; export writes ours so MATLAB, Octave or fuzzylite can open it.

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "control/anfis/model.h"

namespace cubreach::anfis {

/// A `.fis` file that cannot be imported: `what()` reads "FILE:LINE:COLUMN: MESSAGE" (line 0
/// when the problem is the file as a whole, e.g. a missing section).
class FisError : public std::runtime_error {
 public:
  FisError(std::string source, int line, int column, const std::string& message);
  int line() const { return line_; }
  int column() const { return column_; }

 private:
  int line_;
  int column_;
};

/// Parses `.fis` text. Unsupported features (Mamdani, other MF types, OR rules, rule weights
/// other than 1, negated antecedents, AND methods other than prod, wtsum, several outputs) are
/// FisErrors naming where they appear. A model whose output MFs are all `constant` is zero
/// order; otherwise constants become linear MFs with zero coefficients. Input MF parameters
/// padded with zeros, as older toolbox files have them (a gbellmf of [a b c 0]), are read
/// without the zeros, with a warning "FILE:LINE:COLUMN: ..." in `warnings` when given; other
/// surplus values are errors.
Model ParseFis(std::string_view text, const std::string& source,
               std::vector<std::string>* warnings = nullptr);
Model ReadFis(const std::filesystem::path& path, std::vector<std::string>* warnings = nullptr);

/// The `.fis` text of `model`, numbers with 17 significant digits (reads back bit-exactly).
/// Names are written with any quote or line break replaced by '_'.
std::string FormatFis(const Model& model);
/// Writes atomically. Throws std::system_error.
void WriteFis(const std::filesystem::path& path, const Model& model);

}  // namespace cubreach::anfis
