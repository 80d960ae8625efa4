#include "control/anfis/least_squares.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include <fmt/format.h>
#include "control/anfis/vector_kernels.h"

namespace cubreach::anfis {

NormalEquations::NormalEquations(int num_params, int block_rows)
    : padded_((num_params + 3) / 4 * 4),
      block_rows_(std::max(1, block_rows)),
      gram_(Eigen::MatrixXd::Zero(padded_, padded_)),
      rhs_(Eigen::VectorXd::Zero(num_params)),
      block_(static_cast<std::size_t>(block_rows_) * static_cast<std::size_t>(padded_), 0.0),
      block_y_(static_cast<std::size_t>(block_rows_), 0.0) {}

void NormalEquations::Clear() {
  gram_.setZero();
  rhs_.setZero();
  fill_ = 0;
}

double* NormalEquations::NextRow(double y) {
  if (fill_ == block_rows_) Flush();
  // The padding columns are never handed out, so they stay zero for the kernel.
  double* row = block_.data() + static_cast<std::size_t>(fill_) * static_cast<std::size_t>(padded_);
  std::fill_n(row, rhs_.size(), 0.0);
  block_y_[static_cast<std::size_t>(fill_)] = y;
  ++fill_;
  return row;
}

void NormalEquations::Flush() {
  if (fill_ == 0) return;
  const auto padded = static_cast<std::size_t>(padded_);
  detail::GramLowerUpdate(block_.data(), padded, static_cast<std::size_t>(fill_), padded,
                          gram_.data(), padded);
  for (int r = 0; r < fill_; ++r) {
    const Eigen::Map<const Eigen::VectorXd> row(
        block_.data() + static_cast<std::size_t>(r) * padded, rhs_.size());
    rhs_.noalias() += block_y_[static_cast<std::size_t>(r)] * row;
  }
  fill_ = 0;
}

void NormalEquations::Merge(const NormalEquations& other) {
  gram_ += other.gram_;
  rhs_ += other.rhs_;
}

Eigen::MatrixXd NormalEquations::Gram() const {
  const Eigen::Index p = rhs_.size();
  return gram_.topLeftCorner(p, p).selfadjointView<Eigen::Lower>();
}

LeastSquaresSolution SolveNormalEquations(const NormalEquations& eq, double ridge,
                                          double fallback_ridge) {
  const int p = eq.num_params();
  LeastSquaresSolution out;
  Eigen::MatrixXd g = eq.Gram();
  {
    const Eigen::LDLT<Eigen::MatrixXd> diag(g);
    const Eigen::VectorXd d = diag.vectorD().cwiseAbs();
    const double dmax = d.size() > 0 ? d.maxCoeff() : 0.0;
    out.rcond = dmax > 0.0 ? d.minCoeff() / dmax : 0.0;
    if (!std::isfinite(out.rcond)) out.rcond = 0.0;
  }
  out.rank_deficient = out.rcond < 1e-12;
  double lambda = ridge;
  if (lambda == 0.0 && out.rank_deficient) {
    const double scale = std::max(g.diagonal().maxCoeff(), 1e-300);
    lambda = fallback_ridge * scale;
  }
  out.ridge_used = lambda;
  g.diagonal().array() += lambda;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(g);
  const Eigen::VectorXd theta = ldlt.solve(eq.rhs());
  out.theta.assign(theta.data(), theta.data() + p);
  for (double& v : out.theta) {
    if (!std::isfinite(v)) v = 0.0;
  }
  return out;
}

std::string RankDeficiencyNote(const LeastSquaresSolution& solution, const std::string& where) {
  return fmt::format(
      "{}: the consequent least-squares problem is rank deficient (reciprocal condition {:.3g}): "
      "some rules fire too weakly on the data or inputs are collinear; regularised with ridge "
      "{:.3g}",
      where, solution.rcond, solution.ridge_used);
}

}  // namespace cubreach::anfis
