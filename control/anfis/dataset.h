#pragma once

/// @file
/// Training and checking data in memory: n inputs and one output per sample, loaded from the
/// toolbox's text convention (one sample per line, the last column is the output) or filled
/// directly from arrays (e.g. by motor babbling).

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace cubreach::anfis {

/// Samples stored row-major. Copyable and movable.
class Dataset {
 public:
  Dataset() = default;
  /// An empty dataset of `num_inputs` inputs; `source` names it in error messages.
  explicit Dataset(int num_inputs, std::string source = "data");
  /// From arrays: `inputs` is num_samples × num_inputs row-major, `outputs` num_samples.
  /// Throws AnfisError if the sizes disagree or a value is not finite (naming the sample).
  Dataset(std::vector<double> inputs, std::vector<double> outputs, int num_inputs,
          std::string source = "data");

  /// Appends one sample (throws AnfisError on a wrong size or a non-finite value).
  void Add(std::span<const double> x, double y);
  void Reserve(int num_samples);

  int num_samples() const { return static_cast<int>(outputs_.size()); }
  int num_inputs() const { return num_inputs_; }
  std::span<const double> input(int s) const {
    return {inputs_.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(num_inputs_),
            static_cast<std::size_t>(num_inputs_)};
  }
  double output(int s) const { return outputs_[static_cast<std::size_t>(s)]; }
  std::span<const double> inputs() const { return inputs_; }
  std::span<const double> outputs() const { return outputs_; }
  const std::string& source() const { return source_; }
  void set_source(std::string source) { source_ = std::move(source); }
  /// The source line of sample s (1-based) when loaded from a file, else 0.
  int source_line(int s) const { return lines_.empty() ? 0 : lines_[static_cast<std::size_t>(s)]; }

  /// Column minimum and maximum of input j (or of the output for j = num_inputs()).
  std::pair<double, double> ColumnRange(int j) const;

  /// FNV-1a 64-bit hash of the sample count, input count and every value's bytes, as 16 hex
  /// digits: identifies the training data in a model file's provenance.
  std::string Hash() const;

  /// The samples at `indices`, in that order.
  Dataset Subset(std::span<const int> indices, std::string source) const;

 private:
  int num_inputs_{0};
  std::vector<double> inputs_;
  std::vector<double> outputs_;
  std::vector<int> lines_;
  std::string source_{"data"};
  friend Dataset LoadDataset(const std::filesystem::path& path, int expected_inputs);
};

/// Reads a data file: numbers separated by spaces, tabs or commas, one sample per line, the
/// last column the output; blank lines and lines starting with '#' or '%' are skipped.
/// `expected_inputs` > 0 demands that many input columns. Throws files::TableError naming
/// FILE:LINE:COLUMN for NaN/Inf, junk, short or long rows.
Dataset LoadDataset(const std::filesystem::path& path, int expected_inputs = 0);

/// How to hold data out for checking.
enum class SplitMode {
  kRandom,  ///< a seeded random permutation (babbling data)
  kTail,    ///< the last fraction, in order (time series)
};

/// Splits `data` into (training, checking) with about `check_fraction` of the samples held
/// out. Deterministic for a given seed.
std::pair<Dataset, Dataset> SplitDataset(const Dataset& data, double check_fraction,
                                         SplitMode mode = SplitMode::kRandom,
                                         std::uint64_t seed = 1);

/// Throws AnfisError naming the data source and the column when an input column is constant
/// (it would give membership functions of zero width).
void CheckNoConstantInput(const Dataset& data);

/// Checks that `data` can train a model with `num_params` modifiable parameters: at least that
/// many samples and no constant input column. Throws AnfisError naming the data source and the
/// column.
void ValidateTrainingData(const Dataset& data, int num_params);

/// Root-mean-square error of `predicted` against the outputs.
double Rmse(const Dataset& data, std::span<const double> predicted);
/// Non-dimensional error index: RMSE / population standard deviation of the target.
double Ndei(const Dataset& data, std::span<const double> predicted);
/// Average percentage error (Jang's APE): mean of |T − O| / |T| · 100 %.
double Ape(const Dataset& data, std::span<const double> predicted);

}  // namespace cubreach::anfis
