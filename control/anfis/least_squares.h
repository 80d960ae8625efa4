#pragma once

/// @file
/// Normal equations for the consequent least-squares problems (genfis2 and every hybrid epoch),
/// accumulated in row blocks per worker thread and solved by Cholesky-type factorisation.

#include <string>
#include <vector>

#include <Eigen/Core>

#include <vector>

namespace cubreach::anfis {

/// One worker's share of AᵀA and Aᵀy. The regressor rows are written into a preallocated
/// row-major block and folded in with a symmetric rank-k update every `block_rows` samples, so
/// adding a sample never allocates. Copyable and movable.
class NormalEquations {
 public:
  NormalEquations() = default;
  /// 64 rows of up to ~300 parameters stay in a core's L2 cache during the update.
  NormalEquations(int num_params, int block_rows = 64);

  /// Zeroes the sums (keeps the buffers).
  void Clear();
  /// The row (num_params values, zeroed) to fill for the next sample, whose target is y. Valid
  /// until the next call of NextRow or Flush.
  double* NextRow(double y);
  /// Folds pending rows into the sums.
  void Flush();
  /// Adds another worker's (flushed) sums into this one.
  void Merge(const NormalEquations& other);

  int num_params() const { return static_cast<int>(rhs_.size()); }
  /// AᵀA, symmetric (after Flush).
  Eigen::MatrixXd Gram() const;
  const Eigen::VectorXd& rhs() const { return rhs_; }

 private:
  int padded_{0};  // num_params rounded up to a multiple of 4
  int block_rows_{0};
  Eigen::MatrixXd gram_;  // padded × padded, lower triangle meaningful
  Eigen::VectorXd rhs_;
  std::vector<double> block_;  // block_rows × padded, row-major: a row is one sample
  std::vector<double> block_y_;
  int fill_{0};
};

/// Result of solving (AᵀA + ridge·I) θ = Aᵀy.
struct LeastSquaresSolution {
  std::vector<double> theta;
  /// Smallest over largest pivot of the LDLᵀ factorisation of AᵀA (no ridge): an estimate of
  /// the reciprocal condition number.
  double rcond{0.0};
  /// AᵀA was numerically rank deficient (rcond < 1e-12): the solution is the ridge-regularised
  /// one.
  bool rank_deficient{false};
  double ridge_used{0.0};
};

/// Solves the normal equations with the given ridge. When `ridge` is 0 and AᵀA is rank
/// deficient, `fallback_ridge` (scaled by the largest diagonal of AᵀA) is used instead.
LeastSquaresSolution SolveNormalEquations(const NormalEquations& eq, double ridge,
                                          double fallback_ridge = 1e-10);

/// The message reported for a rank-deficient solve, e.g. in training warnings.
std::string RankDeficiencyNote(const LeastSquaresSolution& solution, const std::string& where);

}  // namespace cubreach::anfis
