#pragma once

/// @file
/// On-line adaptation of a trained model's consequents by recursive least squares with a
/// forgetting factor λ, sample by sample (the toolbox's `anfisKalman` recursion):
///   S ← (S − S a aᵀ S / (λ + aᵀ S a)) / λ,   θ ← θ + S a (y − aᵀ θ)
/// with a the sample's regressor (rule-major w̄_i x, w̄_i). The premise is kept.

#include <span>
#include <vector>

#include "control/anfis/dataset.h"
#include "control/anfis/model.h"

namespace cubreach::anfis {

struct RlsOptions {
  /// λ in (0, 1]: 1 never forgets; 0.98 halves an old sample's weight in about 35 updates.
  double forgetting_factor{0.99};
  /// S₀ = this · I at Reset (the toolbox uses 10⁶ when it starts from nothing). A trained model
  /// is better primed from its training data with Prime().
  double initial_covariance{1e6};
  /// When > 0, forgetting is suspended while trace(S) exceeds this, so that S cannot grow
  /// without bound when the samples stop exciting some rules ("covariance wind-up").
  double max_covariance_trace{0.0};
};

/// The RLS state for one model shape. Update() is real-time safe: no allocation, no lock, no
/// exception. Copyable and movable.
class RlsAdapter {
 public:
  RlsAdapter() = default;
  /// Allocates S for `model`'s consequent count and resets it. Throws AnfisError on bad options.
  explicit RlsAdapter(const Model& model, const RlsOptions& options = {});

  /// S = initial_covariance · I.
  void Reset();
  /// S = (AᵀA + ridge·I)⁻¹ over `data` (λ = 1): the covariance the batch least squares of the
  /// consequents on `data` ends with, so that adaptation starts with the confidence training
  /// earned. Not real-time. Throws AnfisError if the shapes do not match.
  void Prime(const Model& model, const Dataset& data, double ridge = 1e-6);

  /// One sample (x, y): updates `model`'s consequents in place. Returns false (model and state
  /// unchanged) if x is not finite, fires no rule, the workspace or the model's shape do not
  /// fit, or y is not finite.
  bool Update(Model* model, std::span<const double> x, double y, Workspace* workspace) noexcept;

  int num_params() const { return num_params_; }
  /// The covariance S, row-major num_params × num_params.
  std::span<const double> covariance() const { return s_; }
  double CovarianceTrace() const noexcept;
  const RlsOptions& options() const { return options_; }
  void set_forgetting_factor(double lambda);

 private:
  RlsOptions options_;
  int num_params_{0};
  int num_rules_{0};
  int num_inputs_{0};
  std::vector<double> s_;      // P × P
  std::vector<double> a_;      // regressor
  std::vector<double> sa_;     // S a
  std::vector<double> theta_;  // consequents in regressor order
  std::vector<double> wbar_;
};

}  // namespace cubreach::anfis
