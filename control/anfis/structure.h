#pragma once

/// @file
/// Initial structure from data, as the toolbox builds it: grid partition (`genfis1` with
/// `genparam`'s initial membership functions) and subtractive clustering (`subclust`, Chiu
/// 1994) followed by `genfis2`'s one-rule-per-cluster model with least-squares consequents.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "control/anfis/dataset.h"
#include "control/anfis/model.h"

namespace cubreach::anfis {

class ThreadPool;

/// Grid partition options (genfis1).
struct GridOptions {
  /// MFs per input: one value for every input, or one per input. Each ≥ 2.
  std::vector<int> num_mfs{2};
  MfType mf_type{MfType::kGbell};
  Order order{Order::kFirst};
  /// Optional input ranges to place the MFs on instead of the data's column min/max (e.g. the
  /// range over training and checking data, as the toolbox's Mackey–Glass demo does).
  std::vector<std::pair<double, double>> input_ranges;
};

/// genfis1: m_j MFs on input j over [min, max] with a = (max − min)/(2(m − 1)), b = 2,
/// c = linspace(min, max, m) (gauss: σ = a/√(2 ln 2)); all Π m_j rules, the first input's MF
/// index most significant; consequents 0; ranges from the data. Throws AnfisError on a constant
/// input column or bad options.
Model GridPartition(const Dataset& data, const GridOptions& options);

/// Subtractive clustering options (subclust). The defaults are the toolbox's.
struct ClusterOptions {
  /// Range of influence per dimension in the unit hyperbox, in (0, 1]; one value for all
  /// dimensions or one per dimension (inputs then output for genfis2).
  std::vector<double> radii{0.5};
  double squash{1.25};
  double accept{0.5};
  double reject{0.15};
  /// Optional [min, max] per dimension for normalisation (the toolbox's xBounds); empty means
  /// the data's column ranges.
  std::vector<std::pair<double, double>> bounds;
};

/// Cluster centres (one row-major row of `num_dims` per cluster, data units) and the shared
/// σ per dimension, σ_j = r_j (max_j − min_j)/√8.
struct Clusters {
  int num_dims{0};
  std::vector<double> centers;
  std::vector<double> sigmas;
  std::vector<double> min;  ///< normalisation bounds actually used
  std::vector<double> max;
  int num_clusters() const {
    return num_dims == 0 ? 0 : static_cast<int>(centers.size()) / num_dims;
  }
};

/// subclust on row-major points (num_points × num_dims). Exactly the toolbox's accept/reject
/// loop; potentials are computed on all cores when `pool` is given. Throws AnfisError for radii
/// outside (0, 1], wrong sizes, or accept < reject.
Clusters SubtractiveClustering(std::span<const double> points, int num_dims,
                               const ClusterOptions& options, ThreadPool* pool = nullptr);

/// genfis2: clusters [inputs output], one rule per cluster with gaussmf [σ_j c_ij] on every
/// input, first-order consequents by linear least squares. A rank-deficient least-squares
/// problem is regularised; a note is appended to `warnings` (if given). Throws AnfisError on a
/// constant input column, bad options, or fewer samples than consequent parameters.
Model Genfis2(const Dataset& data, const ClusterOptions& options, ThreadPool* pool = nullptr,
              std::vector<std::string>* warnings = nullptr);

/// Fits the consequents of `model` to `data` by one batch least-squares solve (the premise kept),
/// as genfis2 does. Returns the note of a rank-deficient solve, or an empty string.
std::string FitConsequents(Model* model, const Dataset& data, ThreadPool* pool = nullptr,
                           double ridge = 0.0);

}  // namespace cubreach::anfis
