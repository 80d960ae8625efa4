#include "control/anfis/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <random>

#include <fmt/format.h>

#include "control/anfis/model.h"
#include "core/numeric_table.h"

namespace cubreach::anfis {

namespace {
std::size_t Sz(int v) {
  return static_cast<std::size_t>(v);
}
}  // namespace

Dataset::Dataset(int num_inputs, std::string source)
    : num_inputs_(num_inputs), source_(std::move(source)) {
  if (num_inputs <= 0)
    throw AnfisError(fmt::format("{}: a dataset needs at least one input", source_));
}

Dataset::Dataset(std::vector<double> inputs, std::vector<double> outputs, int num_inputs,
                 std::string source)
    : num_inputs_(num_inputs),
      inputs_(std::move(inputs)),
      outputs_(std::move(outputs)),
      source_(std::move(source)) {
  if (num_inputs <= 0)
    throw AnfisError(fmt::format("{}: a dataset needs at least one input", source_));
  if (inputs_.size() != outputs_.size() * Sz(num_inputs)) {
    throw AnfisError(fmt::format("{}: {} input values do not make {} samples of {} inputs", source_,
                                 inputs_.size(), outputs_.size(), num_inputs));
  }
  for (int s = 0; s < num_samples(); ++s) {
    for (int j = 0; j < num_inputs_; ++j) {
      if (!std::isfinite(input(s)[Sz(j)])) {
        throw AnfisError(
            fmt::format("{}: sample {} input {} is not finite", source_, s + 1, j + 1));
      }
    }
    if (!std::isfinite(outputs_[Sz(s)])) {
      throw AnfisError(fmt::format("{}: sample {} output is not finite", source_, s + 1));
    }
  }
}

void Dataset::Add(std::span<const double> x, double y) {
  if (static_cast<int>(x.size()) != num_inputs_) {
    throw AnfisError(fmt::format("{}: a sample of {} inputs added to data of {} inputs", source_,
                                 x.size(), num_inputs_));
  }
  for (std::size_t j = 0; j < x.size(); ++j) {
    if (!std::isfinite(x[j])) {
      throw AnfisError(
          fmt::format("{}: sample {} input {} is not finite", source_, num_samples() + 1, j + 1));
    }
  }
  if (!std::isfinite(y)) {
    throw AnfisError(fmt::format("{}: sample {} output is not finite", source_, num_samples() + 1));
  }
  inputs_.insert(inputs_.end(), x.begin(), x.end());
  outputs_.push_back(y);
  if (!lines_.empty()) lines_.push_back(0);
}

void Dataset::Reserve(int num_samples) {
  inputs_.reserve(Sz(num_samples) * Sz(num_inputs_));
  outputs_.reserve(Sz(num_samples));
}

std::pair<double, double> Dataset::ColumnRange(int j) const {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (int s = 0; s < num_samples(); ++s) {
    const double v = j == num_inputs_ ? outputs_[Sz(s)] : input(s)[Sz(j)];
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  return {lo, hi};
}

std::string Dataset::Hash() const {
  std::uint64_t h = 14695981039346656037ULL;
  auto mix = [&h](const void* data, std::size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) {
      h ^= bytes[i];
      h *= 1099511628211ULL;
    }
  };
  const std::uint64_t dims[2] = {static_cast<std::uint64_t>(num_samples()),
                                 static_cast<std::uint64_t>(num_inputs_)};
  mix(dims, sizeof dims);
  for (int s = 0; s < num_samples(); ++s) {
    mix(input(s).data(), input(s).size_bytes());
    mix(&outputs_[Sz(s)], sizeof(double));
  }
  return fmt::format("{:016x}", h);
}

Dataset Dataset::Subset(std::span<const int> indices, std::string source) const {
  Dataset out(num_inputs_, std::move(source));
  out.Reserve(static_cast<int>(indices.size()));
  for (int s : indices) {
    out.inputs_.insert(out.inputs_.end(), input(s).begin(), input(s).end());
    out.outputs_.push_back(outputs_[Sz(s)]);
    if (!lines_.empty()) out.lines_.push_back(lines_[Sz(s)]);
  }
  return out;
}

Dataset LoadDataset(const std::filesystem::path& path, int expected_inputs) {
  files::TableOptions options;
  options.min_cols = 2;
  if (expected_inputs > 0) options.exact_cols = expected_inputs + 1;
  const files::NumericTable table = files::ReadNumericTable(path, options);
  Dataset data(table.num_cols - 1, path.string());
  data.Reserve(table.num_rows);
  for (int r = 0; r < table.num_rows; ++r) {
    const double* row = table.values.data() + Sz(r) * Sz(table.num_cols);
    data.inputs_.insert(data.inputs_.end(), row, row + table.num_cols - 1);
    data.outputs_.push_back(row[table.num_cols - 1]);
  }
  data.lines_ = table.source_lines;
  return data;
}

std::pair<Dataset, Dataset> SplitDataset(const Dataset& data, double check_fraction, SplitMode mode,
                                         std::uint64_t seed) {
  if (!(check_fraction > 0.0 && check_fraction < 1.0)) {
    throw AnfisError(fmt::format("{}: the checking fraction must be in (0, 1), got {}",
                                 data.source(), check_fraction));
  }
  const int n = data.num_samples();
  const int num_check = static_cast<int>(std::lround(check_fraction * n));
  if (num_check < 1 || num_check >= n) {
    throw AnfisError(fmt::format("{}: {} samples cannot be split with a checking fraction of {}",
                                 data.source(), n, check_fraction));
  }
  std::vector<int> order(Sz(n));
  std::iota(order.begin(), order.end(), 0);
  if (mode == SplitMode::kRandom) {
    std::mt19937_64 rng(seed);
    // Fisher–Yates with our own index draw: std::shuffle's sequence is implementation-defined.
    for (int i = n - 1; i > 0; --i) {
      const int k = static_cast<int>(rng() % static_cast<std::uint64_t>(i + 1));
      std::swap(order[Sz(i)], order[Sz(k)]);
    }
  }
  std::vector<int> train(order.begin(), order.end() - num_check);
  std::vector<int> check(order.end() - num_check, order.end());
  if (mode == SplitMode::kRandom) {
    std::sort(train.begin(), train.end());
    std::sort(check.begin(), check.end());
  }
  return {data.Subset(train, data.source() + " (training part)"),
          data.Subset(check, data.source() + " (checking part)")};
}

void ValidateTrainingData(const Dataset& data, int num_params) {
  if (data.num_samples() < num_params) {
    throw AnfisError(fmt::format(
        "{}: {} samples are fewer than the model's {} modifiable parameters; give more data or "
        "fewer membership functions / rules",
        data.source(), data.num_samples(), num_params));
  }
  CheckNoConstantInput(data);
}

void CheckNoConstantInput(const Dataset& data) {
  for (int j = 0; j < data.num_inputs(); ++j) {
    const auto [lo, hi] = data.ColumnRange(j);
    if (lo == hi) {
      throw AnfisError(fmt::format(
          "{}: input column {} is constant ({} on every row); it carries no information and "
          "gives membership functions of zero width — remove it",
          data.source(), j + 1, lo));
    }
  }
}

double Rmse(const Dataset& data, std::span<const double> predicted) {
  double sse = 0.0;
  for (int s = 0; s < data.num_samples(); ++s) {
    const double e = data.output(s) - predicted[Sz(s)];
    sse += e * e;
  }
  return std::sqrt(sse / data.num_samples());
}

double Ndei(const Dataset& data, std::span<const double> predicted) {
  double mean = 0.0;
  for (int s = 0; s < data.num_samples(); ++s) mean += data.output(s);
  mean /= data.num_samples();
  double var = 0.0;
  for (int s = 0; s < data.num_samples(); ++s) {
    var += (data.output(s) - mean) * (data.output(s) - mean);
  }
  return Rmse(data, predicted) / std::sqrt(var / data.num_samples());
}

double Ape(const Dataset& data, std::span<const double> predicted) {
  double sum = 0.0;
  for (int s = 0; s < data.num_samples(); ++s) {
    sum += std::fabs(data.output(s) - predicted[Sz(s)]) / std::fabs(data.output(s));
  }
  return 100.0 * sum / data.num_samples();
}

}  // namespace cubreach::anfis
