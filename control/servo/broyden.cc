#include "control/servo/broyden.h"

#include <cmath>
#include <numbers>

namespace cubreach::control {

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;

// Rank-one update of the rows valid in both observations.
bool RankOne(double rate, double min_step, const JointVector& dq, const FeatureVector& ds,
             const FeatureMask& valid_a, const FeatureMask& valid_b, const FeatureJacobian& J,
             FeatureJacobian* target) {
  const double n2 = dq.squaredNorm();
  if (!(n2 >= min_step * min_step)) return false;
  for (int i = 0; i < kNumFeatures; ++i) {
    if (!valid_a[static_cast<std::size_t>(i)] || !valid_b[static_cast<std::size_t>(i)]) continue;
    const double residual = ds(i) - J.row(i).dot(dq);
    target->row(i) += (rate * residual / n2) * dq.transpose();
  }
  return true;
}
}  // namespace

void BroydenModel::Predict(const JointVector& q, FeatureVector* features,
                           FeatureJacobian* jacobian) {
  *features = s_anchor_ + J_ * (q - q_anchor_);
  if (jacobian != nullptr) *jacobian = J_;
}

void BroydenModel::Reset(const FeatureJacobian& J, const JointVector& q, const FeatureVector& s) {
  J_ = J;
  q_anchor_ = q_update_ = q;
  s_anchor_ = s_update_ = s;
  update_valid_.fill(true);
  initialised_ = true;
  updates_ = 0;
}

void BroydenModel::Observe(const JointVector& q, const FeatureVector& s, const FeatureMask& valid) {
  if (!initialised_) return;
  if (RankOne(config_.rate, config_.min_step_deg * kDegToRad, q - q_update_, s - s_update_,
              update_valid_, valid, J_, &J_)) {
    ++updates_;
    q_update_ = q;
    for (int i = 0; i < kNumFeatures; ++i) {
      const auto k = static_cast<std::size_t>(i);
      if (valid[k]) s_update_(i) = s(i);
      update_valid_[k] = valid[k];
    }
  }
  // Re-anchor: measured features as seen, the others where the old estimate puts them.
  const FeatureVector predicted = s_anchor_ + J_ * (q - q_anchor_);
  for (int i = 0; i < kNumFeatures; ++i) {
    s_anchor_(i) = valid[static_cast<std::size_t>(i)] ? s(i) : predicted(i);
  }
  q_anchor_ = q;
}

void BroydenCorrection::Reset() {
  delta_.setZero();
  has_last_ = false;
  updates_ = 0;
}

void BroydenCorrection::Observe(const JointVector& q, const FeatureVector& s,
                                const FeatureMask& valid, const FeatureJacobian& model_jacobian) {
  if (has_last_) {
    const FeatureJacobian J = model_jacobian + delta_;
    if (RankOne(config_.rate, config_.min_step_deg * kDegToRad, q - q_last_, s - s_last_,
                last_valid_, valid, J, &delta_)) {
      ++updates_;
    } else {
      return;  // keep the old point: the motion is still too small to learn from
    }
  }
  q_last_ = q;
  s_last_ = s;
  last_valid_ = valid;
  has_last_ = true;
}

void JacobianProbe::Start(const JointVector& q0, const JointVector& lo, const JointVector& hi,
                          double now_s) {
  command_ = q0;
  const double step = config_.probe_step_deg * kDegToRad;
  for (int j = 0; j < kNumModelJoints; ++j) {
    // Away from the nearer limit, so that the probe stays inside the box.
    delta_(j) = (hi(j) - q0(j) >= q0(j) - lo(j)) ? step : -step;
  }
  J_.setZero();
  last_valid_.fill(false);
  phase_start_s_ = now_s;
  phase_ = 0;
  done_ = false;
}

bool JacobianProbe::Observe(double now_s, double capture_s, const FeatureVector& s,
                            const FeatureMask& valid) {
  if (phase_ < 0 || done_) return done_;
  if (capture_s < phase_start_s_ + config_.probe_settle_s) return false;
  if (phase_ > 0) {
    const int j = phase_ - 1;
    for (int i = 0; i < kNumFeatures; ++i) {
      const auto k = static_cast<std::size_t>(i);
      J_(i, j) = (valid[k] && last_valid_[k]) ? (s(i) - s_last_(i)) / delta_(j) : 0.0;
    }
  }
  for (int i = 0; i < kNumFeatures; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (valid[k]) s_last_(i) = s(i);
    last_valid_[k] = valid[k];
  }
  if (phase_ == kNumModelJoints) {
    done_ = true;
    return true;
  }
  command_(phase_) += delta_(phase_);
  ++phase_;
  phase_start_s_ = now_s;
  return false;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::BroydenConfig>::Describe(Fields<control::BroydenConfig>* f) {
  using C = control::BroydenConfig;
  f->Add("rate", &C::rate, "Broyden update rate beta", Range{0.0, 1.0});
  f->Add("min_step_deg", &C::min_step_deg,
         "Joint motion below which no update is made [deg]", Range{0.0, 30.0});
  f->Add("probe_step_deg", &C::probe_step_deg, "Probe move per joint [deg]", Range{0.1, 30.0});
  f->Add("probe_settle_s", &C::probe_settle_s, "Wait after each probe move [s]",
         Range{0.0, 10.0});
}
}  // namespace cubreach::config
