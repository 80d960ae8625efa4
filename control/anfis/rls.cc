#include "control/anfis/rls.h"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/Cholesky>

#include "control/anfis/least_squares.h"

namespace cubreach::anfis {

namespace {
std::size_t Sz(int v) {
  return static_cast<std::size_t>(v);
}
}  // namespace

RlsAdapter::RlsAdapter(const Model& model, const RlsOptions& options)
    : options_(options),
      num_params_(model.num_consequent_params()),
      num_rules_(model.num_rules()),
      num_inputs_(model.num_inputs()),
      s_(Sz(num_params_) * Sz(num_params_)),
      a_(Sz(num_params_)),
      sa_(Sz(num_params_)),
      theta_(Sz(num_params_)),
      wbar_(Sz(num_rules_)) {
  set_forgetting_factor(options.forgetting_factor);
  if (!(options.initial_covariance > 0.0)) {
    throw AnfisError(
        fmt::format("RLS: the initial covariance must be > 0, got {}", options.initial_covariance));
  }
  Reset();
}

void RlsAdapter::set_forgetting_factor(double lambda) {
  if (!(lambda > 0.0 && lambda <= 1.0)) {
    throw AnfisError(fmt::format("RLS: the forgetting factor must be in (0, 1], got {}", lambda));
  }
  options_.forgetting_factor = lambda;
}

void RlsAdapter::Reset() {
  std::fill(s_.begin(), s_.end(), 0.0);
  for (int i = 0; i < num_params_; ++i)
    s_[Sz(i) * Sz(num_params_) + Sz(i)] = options_.initial_covariance;
}

void RlsAdapter::Prime(const Model& model, const Dataset& data, double ridge) {
  if (model.num_consequent_params() != num_params_ || model.num_inputs() != data.num_inputs()) {
    throw AnfisError("RLS: Prime() with a model or data of another shape");
  }
  if (!(ridge > 0.0)) throw AnfisError("RLS: Prime() needs a ridge > 0");
  NormalEquations eq(num_params_);
  Workspace ws(model);
  for (int s = 0; s < data.num_samples(); ++s) {
    if (!model.NormalizedFiring(data.input(s), wbar_, &ws)) continue;
    double* row = eq.NextRow(data.output(s));
    model.BuildRegressor(data.input(s), wbar_, {row, Sz(num_params_)});
  }
  eq.Flush();
  Eigen::MatrixXd g = eq.Gram();
  g.diagonal().array() += ridge;
  const Eigen::MatrixXd inv = g.ldlt().solve(Eigen::MatrixXd::Identity(num_params_, num_params_));
  for (int r = 0; r < num_params_; ++r) {
    for (int c = 0; c < num_params_; ++c) {
      // Symmetrise: the recursion keeps S exactly symmetric only if it starts so.
      s_[Sz(r) * Sz(num_params_) + Sz(c)] = 0.5 * (inv(r, c) + inv(c, r));
    }
  }
}

double RlsAdapter::CovarianceTrace() const noexcept {
  double t = 0.0;
  for (int i = 0; i < num_params_; ++i) t += s_[Sz(i) * Sz(num_params_) + Sz(i)];
  return t;
}

bool RlsAdapter::Update(Model* model, std::span<const double> x, double y,
                        Workspace* workspace) noexcept {
  if (model == nullptr || model->num_consequent_params() != num_params_ ||
      model->num_inputs() != num_inputs_ || !std::isfinite(y)) {
    return false;
  }
  if (!model->NormalizedFiring(x, wbar_, workspace)) return false;
  model->BuildRegressor(x, wbar_, a_);
  model->GetConsequentsInRegressorOrder(theta_);
  const std::size_t p = Sz(num_params_);
  const double* a = a_.data();
  double* s = s_.data();
  double* sa = sa_.data();
  // S a and aᵀ S a (S symmetric).
  double a_s_a = 0.0;
  for (std::size_t r = 0; r < p; ++r) {
    const double* row = s + r * p;
    double acc = 0.0;
    for (std::size_t c = 0; c < p; ++c) acc += row[c] * a[c];
    sa[r] = acc;
    a_s_a += a[r] * acc;
  }
  double lambda = options_.forgetting_factor;
  if (options_.max_covariance_trace > 0.0 && CovarianceTrace() > options_.max_covariance_trace) {
    lambda = 1.0;
  }
  const double denom = lambda + a_s_a;
  if (!(denom > 0.0) || !std::isfinite(denom)) return false;
  const double inv_denom = 1.0 / denom;
  const double inv_lambda = 1.0 / lambda;
  // S ← (S − (S a)(S a)ᵀ/denom)/λ; the outer product is symmetric term by term.
  for (std::size_t r = 0; r < p; ++r) {
    double* row = s + r * p;
    const double sr = sa[r];
    for (std::size_t c = 0; c < p; ++c) row[c] = (row[c] - sr * sa[c] * inv_denom) * inv_lambda;
  }
  // θ ← θ + S_new a (y − aᵀθ), with S_new a = S a / denom.
  double pred = 0.0;
  for (std::size_t r = 0; r < p; ++r) pred += a[r] * theta_[r];
  const double err = y - pred;
  for (std::size_t r = 0; r < p; ++r) theta_[r] += sa[r] * inv_denom * err;
  model->SetConsequentsFromRegressorOrder(theta_);
  return true;
}

}  // namespace cubreach::anfis
