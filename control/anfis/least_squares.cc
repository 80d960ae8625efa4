#include "control/anfis/least_squares.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include <fmt/format.h>
#include "control/anfis/cluster_kernel.h"

namespace cubreach::anfis {

NormalEquations::NormalEquations(int num_params, int block_rows)
    : padded_((num_params + 3) / 4 * 4),
      gram_(Eigen::MatrixXd::Zero(padded_, padded_)),
      rhs_(Eigen::VectorXd::Zero(num_params)),
      block_(Eigen::MatrixXd::Zero((block_rows + 3) / 4 * 4, padded_)),
      block_y_(Eigen::VectorXd::Zero((block_rows + 3) / 4 * 4)),
      row_(static_cast<std::size_t>(num_params)) {}

void NormalEquations::Clear() {
  gram_.setZero();
  rhs_.setZero();
  fill_ = 0;
  row_pending_ = false;
}

void NormalEquations::CommitRow() {
  // Column-major block: each parameter's values over the samples are contiguous for the kernel.
  for (std::size_t p = 0; p < row_.size(); ++p)
    block_(fill_, static_cast<Eigen::Index>(p)) = row_[p];
  ++fill_;
  row_pending_ = false;
}

double* NormalEquations::NextRow(double y) {
  if (row_pending_) CommitRow();
  if (fill_ == block_.rows()) Flush();
  block_y_[fill_] = y;
  row_pending_ = true;
  return row_.data();
}

void NormalEquations::Flush() {
  if (row_pending_) CommitRow();
  if (fill_ == 0) return;
  const int rows = (fill_ + 3) / 4 * 4;  // zero-padded to the kernel's multiple of 4
  for (int r = fill_; r < rows; ++r) {
    block_.row(r).setZero();
    block_y_[r] = 0.0;
  }
  detail::GramLowerUpdate(block_.data(), static_cast<std::size_t>(block_.rows()),
                          static_cast<std::size_t>(rows), static_cast<std::size_t>(padded_),
                          gram_.data(), static_cast<std::size_t>(padded_));
  rhs_.noalias() += block_.topLeftCorner(fill_, rhs_.size()).transpose() * block_y_.head(fill_);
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
