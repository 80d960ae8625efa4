#include "control/anfis/least_squares.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <fmt/format.h>

namespace cubreach::anfis {

NormalEquations::NormalEquations(int num_params, int block_rows)
    : gram_(Eigen::MatrixXd::Zero(num_params, num_params)),
      rhs_(Eigen::VectorXd::Zero(num_params)),
      block_(block_rows, num_params),
      block_y_(block_rows) {}

void NormalEquations::Clear() {
  gram_.setZero();
  rhs_.setZero();
  fill_ = 0;
}

double* NormalEquations::NextRow(double y) {
  if (fill_ == block_.rows()) Flush();
  block_y_[fill_] = y;
  return block_.row(fill_++).data();
}

void NormalEquations::Flush() {
  if (fill_ == 0) return;
  const auto rows = block_.topRows(fill_);
  gram_.selfadjointView<Eigen::Lower>().rankUpdate(rows.transpose());
  rhs_.noalias() += rows.transpose() * block_y_.head(fill_);
  fill_ = 0;
}

void NormalEquations::Merge(const NormalEquations& other) {
  gram_.triangularView<Eigen::Lower>() += other.gram_;
  rhs_ += other.rhs_;
}

LeastSquaresSolution SolveNormalEquations(const NormalEquations& eq, double ridge,
                                          double fallback_ridge) {
  const int p = eq.num_params();
  LeastSquaresSolution out;
  Eigen::MatrixXd g = eq.gram().selfadjointView<Eigen::Lower>();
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
