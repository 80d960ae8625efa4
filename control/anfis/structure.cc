#include "control/anfis/structure.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <fmt/format.h>
#include <Eigen/Core>

#include "control/anfis/vector_kernels.h"
#include "control/anfis/least_squares.h"
#include "control/anfis/thread_pool.h"

namespace cubreach::anfis {

namespace {
std::size_t Sz(int v) {
  return static_cast<std::size_t>(v);
}
}  // namespace

Model GridPartition(const Dataset& data, const GridOptions& options) {
  const int n = data.num_inputs();
  if (data.num_samples() == 0) throw AnfisError(data.source() + ": no samples");
  if (options.num_mfs.size() != 1 && static_cast<int>(options.num_mfs.size()) != n) {
    throw AnfisError(
        fmt::format("grid partition: {} MF counts given for {} inputs", options.num_mfs.size(), n));
  }
  if (!options.input_ranges.empty() && static_cast<int>(options.input_ranges.size()) != n) {
    throw AnfisError(fmt::format("grid partition: {} input ranges given for {} inputs",
                                 options.input_ranges.size(), n));
  }
  if (options.input_ranges.empty()) CheckNoConstantInput(data);
  ModelSpec spec;
  spec.name = "anfis";
  spec.order = options.order;
  std::vector<int> counts;
  double num_rules = 1;
  for (int j = 0; j < n; ++j) {
    const int m = options.num_mfs.size() == 1 ? options.num_mfs[0] : options.num_mfs[Sz(j)];
    if (m < 2) {
      throw AnfisError(
          fmt::format("grid partition: input {} needs at least 2 MFs, got {}", j + 1, m));
    }
    counts.push_back(m);
    num_rules *= m;
    const auto range =
        options.input_ranges.empty() ? data.ColumnRange(j) : options.input_ranges[Sz(j)];
    if (!(range.second > range.first)) {
      throw AnfisError(fmt::format("grid partition: input {} range [{}, {}] is empty", j + 1,
                                   range.first, range.second));
    }
    InputVariable in;
    in.name = fmt::format("input{}", j + 1);
    in.range_min = range.first;
    in.range_max = range.second;
    const double a = (range.second - range.first) / (2.0 * (m - 1));
    for (int k = 0; k < m; ++k) {
      const double c = range.first + (range.second - range.first) * k / (m - 1);
      MembershipFunction mf;
      mf.name = fmt::format("in{}mf{}", j + 1, k + 1);
      mf.type = options.mf_type;
      if (options.mf_type == MfType::kGbell) {
        mf.params = {a, 2.0, c};
      } else {
        mf.params = {a / std::sqrt(2.0 * std::log(2.0)), c};
      }
      in.mfs.push_back(std::move(mf));
    }
    spec.inputs.push_back(std::move(in));
  }
  if (num_rules > 1e6) {
    throw AnfisError(
        fmt::format("grid partition: {} rules is too many; use clustering", num_rules));
  }
  const auto [ymin, ymax] = data.ColumnRange(n);
  spec.output = {"output", ymin, ymax};
  const int r_total = static_cast<int>(num_rules);
  for (int r = 0; r < r_total; ++r) {
    Rule rule;
    rule.antecedent.resize(Sz(n));
    int rest = r;
    for (int j = n - 1; j >= 0; --j) {  // last input varies fastest
      rule.antecedent[Sz(j)] = rest % counts[Sz(j)];
      rest /= counts[Sz(j)];
    }
    rule.consequent.assign(options.order == Order::kFirst ? Sz(n) + 1 : 1, 0.0);
    rule.name = fmt::format("out1mf{}", r + 1);
    spec.rules.push_back(std::move(rule));
  }
  return Model(spec);
}

Clusters SubtractiveClustering(std::span<const double> points, int num_dims,
                               const ClusterOptions& options, ThreadPool* pool) {
  if (num_dims <= 0 || points.empty() || points.size() % Sz(num_dims) != 0) {
    throw AnfisError("subtractive clustering: no points, or not a whole number of points");
  }
  const int num_points = static_cast<int>(points.size() / Sz(num_dims));
  std::vector<double> radii;
  if (options.radii.size() == 1) {
    radii.assign(Sz(num_dims), options.radii[0]);
  } else if (static_cast<int>(options.radii.size()) == num_dims) {
    radii = options.radii;
  } else {
    throw AnfisError(
        fmt::format("subtractive clustering: {} radii given; give one, or one per dimension ({})",
                    options.radii.size(), num_dims));
  }
  for (std::size_t k = 0; k < radii.size(); ++k) {
    if (!(radii[k] > 0.0 && radii[k] <= 1.0)) {
      throw AnfisError(fmt::format(
          "subtractive clustering: radius {} of dimension {} is outside (0, 1] (radii are in "
          "units of the normalised data range)",
          radii[k], k + 1));
    }
  }
  if (!(options.squash > 0.0) || !(options.accept > 0.0 && options.accept <= 1.0) ||
      !(options.reject >= 0.0 && options.reject <= options.accept)) {
    throw AnfisError(fmt::format(
        "subtractive clustering: need squash > 0 and 0 ≤ reject ≤ accept ≤ 1 (got squash {}, "
        "accept {}, reject {})",
        options.squash, options.accept, options.reject));
  }
  Clusters out;
  out.num_dims = num_dims;
  out.min.resize(Sz(num_dims));
  out.max.resize(Sz(num_dims));
  if (options.bounds.empty()) {
    for (int k = 0; k < num_dims; ++k) {
      double lo = points[Sz(k)];
      double hi = lo;
      for (int p = 0; p < num_points; ++p) {
        lo = std::min(lo, points[Sz(p) * Sz(num_dims) + Sz(k)]);
        hi = std::max(hi, points[Sz(p) * Sz(num_dims) + Sz(k)]);
      }
      if (lo == hi) {  // the toolbox widens a zero range so that σ is defined
        lo -= 0.0001 * (1.0 + std::fabs(lo));
        hi += 0.0001 * (1.0 + std::fabs(hi));
      }
      out.min[Sz(k)] = lo;
      out.max[Sz(k)] = hi;
    }
  } else {
    if (static_cast<int>(options.bounds.size()) != num_dims) {
      throw AnfisError(fmt::format("subtractive clustering: {} bounds given for {} dimensions",
                                   options.bounds.size(), num_dims));
    }
    for (int k = 0; k < num_dims; ++k) {
      out.min[Sz(k)] = options.bounds[Sz(k)].first;
      out.max[Sz(k)] = options.bounds[Sz(k)].second;
      if (!(out.max[Sz(k)] != out.min[Sz(k)]) || !std::isfinite(out.min[Sz(k)]) ||
          !std::isfinite(out.max[Sz(k)])) {
        throw AnfisError(
            fmt::format("subtractive clustering: bounds of dimension {} have a data "
                        "range of zero",
                        k + 1));
      }
    }
  }
  // Normalised data, one column per dimension (vectorises the distance sums over points).
  Eigen::ArrayXXd x(num_points, num_dims);
  for (int p = 0; p < num_points; ++p) {
    for (int k = 0; k < num_dims; ++k) {
      const double v = (points[Sz(p) * Sz(num_dims) + Sz(k)] - out.min[Sz(k)]) /
                       (out.max[Sz(k)] - out.min[Sz(k)]);
      x(p, k) = std::clamp(v, 0.0, 1.0);
    }
  }
  std::vector<double> accum(Sz(num_dims));
  std::vector<double> squash(Sz(num_dims));
  for (int k = 0; k < num_dims; ++k) {
    accum[Sz(k)] = 1.0 / radii[Sz(k)];
    squash[Sz(k)] = 1.0 / (options.squash * radii[Sz(k)]);
  }
  // Potentials P_i = Σ_j exp(−4 ‖(x_i − x_j)/r‖²): O(N²), split over the workers.
  Eigen::ArrayXd potential(num_points);
  std::unique_ptr<ThreadPool> own_pool;
  if (pool == nullptr) {
    own_pool = std::make_unique<ThreadPool>(1);
    pool = own_pool.get();
  }
  const double* cols = x.data();
  const std::size_t stride = Sz(num_points);
  // Each pair is evaluated once (e_ij = e_ji) in cache-sized tiles; row block I goes to part
  // I mod parts, each part sums into its own array and the parts are added in order, so the
  // result does not depend on thread timing.
  constexpr std::size_t kTile = 256;
  const std::size_t num_blocks = (stride + kTile - 1) / kTile;
  const int parts = pool->size();
  std::vector<std::vector<double>> part_sums(Sz(parts));
  pool->Run(parts, [&](int part, int) {
    std::vector<double>& sums = part_sums[Sz(part)];
    sums.assign(stride, 0.0);
    std::vector<double> centre(Sz(num_dims));
    std::vector<double> e(kTile);
    for (std::size_t bi = Sz(part); bi < num_blocks; bi += Sz(parts)) {
      const std::size_t i0 = bi * kTile;
      const std::size_t i1 = std::min(stride, i0 + kTile);
      for (std::size_t bj = bi; bj < num_blocks; ++bj) {
        const std::size_t j0 = bj * kTile;
        const std::size_t j1 = std::min(stride, j0 + kTile);
        for (std::size_t i = i0; i < i1; ++i) {
          const std::size_t js = bj == bi ? i + 1 : j0;  // the diagonal tile: j > i only
          if (js >= j1) continue;
          for (int k = 0; k < num_dims; ++k) centre[Sz(k)] = cols[Sz(k) * stride + i];
          sums[i] += detail::GaussianKernelRow(cols + js, stride, j1 - js, num_dims, centre.data(),
                                               accum.data(), e.data());
          for (std::size_t j = js; j < j1; ++j) sums[j] += e[j - js];
        }
      }
    }
  });
  for (std::size_t i = 0; i < stride; ++i) {
    double p = 1.0;  // exp(0): every point is at distance 0 from itself
    for (int part = 0; part < parts; ++part) p += part_sums[Sz(part)][i];
    potential[static_cast<Eigen::Index>(i)] = p;
  }
  Eigen::Index max_index = 0;
  const double ref = potential.maxCoeff(&max_index);
  double max_pot = ref;
  std::vector<int> centres;
  Eigen::ArrayXd deduct(num_points);
  std::vector<double> centre(Sz(num_dims));
  while (max_pot > 0.0) {
    const double ratio = max_pot / ref;
    int decision = 0;  // 0 stop, 1 accept, 2 drop this point
    if (ratio > options.accept) {
      decision = 1;
    } else if (ratio > options.reject) {
      double min_d2 = -1.0;
      for (int c : centres) {
        double s = 0.0;
        for (int k = 0; k < num_dims; ++k) {
          const double dx = (x(max_index, k) - x(c, k)) * accum[Sz(k)];
          s += dx * dx;
        }
        if (min_d2 < 0.0 || s < min_d2) min_d2 = s;
      }
      decision = ratio + std::sqrt(min_d2) >= 1.0 ? 1 : 2;
    }
    if (decision == 0) break;
    if (decision == 1) {
      const int ci = static_cast<int>(max_index);
      centres.push_back(ci);
      for (int k = 0; k < num_dims; ++k) centre[Sz(k)] = x(ci, k);
      detail::GaussianKernelRow(cols, stride, stride, num_dims, centre.data(), squash.data(),
                                deduct.data());
      potential = (potential - max_pot * deduct).max(0.0);
    } else {
      potential[max_index] = 0.0;
    }
    max_pot = potential.maxCoeff(&max_index);
  }
  for (int c : centres) {
    for (int k = 0; k < num_dims; ++k) {
      out.centers.push_back(x(c, k) * (out.max[Sz(k)] - out.min[Sz(k)]) + out.min[Sz(k)]);
    }
  }
  for (int k = 0; k < num_dims; ++k) {
    out.sigmas.push_back(radii[Sz(k)] * (out.max[Sz(k)] - out.min[Sz(k)]) / std::sqrt(8.0));
  }
  return out;
}

std::string FitConsequents(Model* model, const Dataset& data, ThreadPool* pool, double ridge) {
  const int p = model->num_consequent_params();
  std::unique_ptr<ThreadPool> own_pool;
  if (pool == nullptr) {
    own_pool = std::make_unique<ThreadPool>(1);
    pool = own_pool.get();
  }
  const int workers = pool->size();
  std::vector<NormalEquations> eq(Sz(workers), NormalEquations(p));
  std::vector<Workspace> ws(Sz(workers), Workspace(*model));
  std::vector<std::vector<double>> wbar(Sz(workers), std::vector<double>(Sz(model->num_rules())));
  pool->ParallelFor(data.num_samples(), [&](std::int64_t begin, std::int64_t end, int w) {
    for (std::int64_t s = begin; s < end; ++s) {
      const int si = static_cast<int>(s);
      if (!model->NormalizedFiring(data.input(si), wbar[Sz(w)], &ws[Sz(w)])) {
        throw AnfisError(fmt::format("{}: no rule fires for sample {}{}", data.source(), si + 1,
                                     data.source_line(si) > 0
                                         ? fmt::format(" (line {})", data.source_line(si))
                                         : std::string()));
      }
      double* row = eq[Sz(w)].NextRow(data.output(si));
      model->BuildRegressor(data.input(si), wbar[Sz(w)], {row, Sz(p)});
    }
    eq[Sz(w)].Flush();
  });
  for (int w = 1; w < workers; ++w) eq[0].Merge(eq[Sz(w)]);
  const LeastSquaresSolution sol = SolveNormalEquations(eq[0], ridge);
  model->SetConsequentsFromRegressorOrder(sol.theta);
  return sol.rank_deficient ? RankDeficiencyNote(sol, data.source()) : std::string();
}

Model Genfis2(const Dataset& data, const ClusterOptions& options, ThreadPool* pool,
              std::vector<std::string>* warnings) {
  const int n = data.num_inputs();
  if (data.num_samples() == 0) throw AnfisError(data.source() + ": no samples");
  CheckNoConstantInput(data);
  std::vector<double> points;
  points.reserve(Sz(data.num_samples()) * Sz(n + 1));
  for (int s = 0; s < data.num_samples(); ++s) {
    points.insert(points.end(), data.input(s).begin(), data.input(s).end());
    points.push_back(data.output(s));
  }
  const Clusters clusters = SubtractiveClustering(points, n + 1, options, pool);
  const int num_rules = clusters.num_clusters();
  if (data.num_samples() < num_rules * (n + 1)) {
    throw AnfisError(fmt::format(
        "{}: {} samples are fewer than the {} consequent parameters of the {} clusters found; "
        "give more data or a larger radius",
        data.source(), data.num_samples(), num_rules * (n + 1), num_rules));
  }
  ModelSpec spec;
  spec.name = fmt::format("sug{}1", n);
  spec.order = Order::kFirst;
  for (int j = 0; j < n; ++j) {
    InputVariable in;
    in.name = fmt::format("in{}", j + 1);
    if (options.bounds.empty()) {
      std::tie(in.range_min, in.range_max) = data.ColumnRange(j);
    } else {
      in.range_min = options.bounds[Sz(j)].first;
      in.range_max = options.bounds[Sz(j)].second;
    }
    for (int i = 0; i < num_rules; ++i) {
      MembershipFunction mf;
      mf.name = fmt::format("in{}mf{}", j + 1, i + 1);
      mf.type = MfType::kGauss;
      mf.params = {clusters.sigmas[Sz(j)], clusters.centers[Sz(i) * Sz(n + 1) + Sz(j)]};
      in.mfs.push_back(std::move(mf));
    }
    spec.inputs.push_back(std::move(in));
  }
  spec.output.name = "out1";
  if (options.bounds.empty()) {
    std::tie(spec.output.range_min, spec.output.range_max) = data.ColumnRange(n);
  } else {
    spec.output.range_min = options.bounds[Sz(n)].first;
    spec.output.range_max = options.bounds[Sz(n)].second;
  }
  for (int i = 0; i < num_rules; ++i) {
    Rule rule;
    rule.antecedent.assign(Sz(n), i);
    rule.consequent.assign(Sz(n) + 1, 0.0);
    rule.name = fmt::format("out1mf{}", i + 1);
    spec.rules.push_back(std::move(rule));
  }
  Model model(spec);
  const std::string note = FitConsequents(&model, data, pool, 0.0);
  if (!note.empty() && warnings != nullptr) warnings->push_back(note);
  return model;
}

}  // namespace cubreach::anfis
