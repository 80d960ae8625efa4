#include "control/estimator.h"

#include <algorithm>
#include <cmath>

namespace cubreach::control {

void FeatureEstimator::Reset() {
  history_.Clear();
  ResetBias();
}

void FeatureEstimator::ResetBias() {
  bias_.setZero();
  initialised_.fill(false);
  for (JointVector& q : q_bias_) q.setZero();
  last_innovation_rms_ = 0.0;
}

void FeatureEstimator::RecordJoints(std::int64_t stamp_ns, const JointVector& q) {
  history_.Record(stamp_ns, q);
}

int FeatureEstimator::Correct(const FeatureMeasurement& m, std::int64_t now_ns, FeatureModel* model,
                              JointVector* q_capture) {
  if (model == nullptr) return 0;
  if (static_cast<double>(now_ns - m.capture_ns) * 1e-9 > config_.max_age_s) return 0;
  JointVector q;
  if (!JointsAt(m.capture_ns, &q)) return 0;
  if (q_capture != nullptr) *q_capture = q;
  FeatureVector predicted;
  model->Predict(q, &predicted, nullptr);
  int accepted = 0;
  double sum2 = 0.0;
  int n = 0;
  for (int marker = 0; marker < kNumMarkers; ++marker) {
    for (int eye = 0; eye < 2; ++eye) {
      const int i = FeatureIndex(marker, 2 * eye);
      const auto point = static_cast<std::size_t>(2 * marker + eye);
      if (!m.valid[static_cast<std::size_t>(i)] || !m.valid[static_cast<std::size_t>(i + 1)]) {
        continue;
      }
      if (!std::isfinite(predicted(i)) || !std::isfinite(predicted(i + 1))) continue;
      // The prior: the bias as it holds at the capture joints (kept as it was if rejected).
      const double w = initialised_[point] ? BiasWeight(marker, eye, q) : 0.0;
      const double prior_u = w * bias_(i), prior_v = w * bias_(i + 1);
      const double iu = m.features(i) - predicted(i) - prior_u;
      const double iv = m.features(i + 1) - predicted(i + 1) - prior_v;
      if (initialised_[point] && std::hypot(iu, iv) > config_.gate_px) {
        ++rejected_;
        continue;
      }
      sum2 += iu * iu + iv * iv;
      n += 2;
      if (!initialised_[point]) {
        bias_(i) = m.features(i) - predicted(i);
        bias_(i + 1) = m.features(i + 1) - predicted(i + 1);
        initialised_[point] = true;
      } else {
        bias_(i) = prior_u + config_.bias_rate * iu;
        bias_(i + 1) = prior_v + config_.bias_rate * iv;
      }
      if (std::hypot(bias_(i), bias_(i + 1)) > config_.max_bias_px) {
        // The model is far off here; better to trust it than a runaway correction, and let
        // the next measurement start the point afresh.
        bias_(i) = bias_(i + 1) = 0.0;
        initialised_[point] = false;
      }
      q_bias_[point] = q;
      ++accepted;
      ++accepted_;
    }
  }
  last_innovation_rms_ = n > 0 ? std::sqrt(sum2 / n) : 0.0;
  return accepted;
}

double FeatureEstimator::BiasWeight(int marker, int eye, const JointVector& q) const {
  if (config_.bias_fade_rad <= 0.0) return 1.0;
  const auto point = static_cast<std::size_t>(2 * marker + eye);
  const double beyond = (q - q_bias_[point]).norm() - config_.bias_hold_rad;
  return beyond <= 0.0 ? 1.0 : std::exp(-beyond / config_.bias_fade_rad);
}

void FeatureEstimator::Estimate(const FeatureVector& predicted, const JointVector& q,
                                FeatureVector* estimate) const {
  std::array<double, 2 * kNumMarkers> w{};
  for (int marker = 0; marker < kNumMarkers; ++marker) {
    for (int eye = 0; eye < 2; ++eye) {
      const auto point = static_cast<std::size_t>(2 * marker + eye);
      w[point] = initialised_[point] ? BiasWeight(marker, eye, q) : 0.0;
    }
  }
  for (int eye = 0; eye < 2; ++eye) {
    // The model's error is much the same for all markers of a rigid hand: where a point's own
    // bias has faded (or was never measured), the other markers' of that eye stand in.
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double total = 0.0;
    if (config_.share_bias) {
      for (int marker = 0; marker < kNumMarkers; ++marker) {
        const auto point = static_cast<std::size_t>(2 * marker + eye);
        sum += w[point] * bias_.segment<2>(FeatureIndex(marker, 2 * eye));
        total += w[point];
      }
    }
    for (int marker = 0; marker < kNumMarkers; ++marker) {
      const auto point = static_cast<std::size_t>(2 * marker + eye);
      const int i = FeatureIndex(marker, 2 * eye);
      const double own = w[point];
      Eigen::Vector2d b = own * bias_.segment<2>(i);
      // The others' weighted mean, trusted as far as their weights go (at most 1).
      const double others = total - own;
      if (others > 1e-12) {
        const Eigen::Vector2d shared = (sum - own * bias_.segment<2>(i)) / others;
        b += (1.0 - own) * std::min(1.0, others) * shared;
      }
      estimate->segment<2>(i) = predicted.segment<2>(i) + b;
    }
  }
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::EstimatorConfig>::Describe(Fields<control::EstimatorConfig>* f) {
  using C = control::EstimatorConfig;
  f->Add("bias_rate", &C::bias_rate, "Fraction of each frame's innovation taken into the bias",
         Range{0.01, 1.0});
  f->Add("gate_px", &C::gate_px, "Reject a point this far from its prediction [px]",
         Range{0.1, 1000.0});
  f->Add("max_age_s", &C::max_age_s, "Ignore frames older than this [s]", Range{0.0, 10.0});
  f->Add("max_bias_px", &C::max_bias_px, "A bias beyond this restarts the point [px]",
         Range{0.1, 1000.0});
  f->Add("bias_hold_rad", &C::bias_hold_rad,
         "Joint distance from a point's last measurement over which its bias holds [rad]",
         Range{0.0, 10.0});
  f->Add("share_bias", &C::share_bias,
         "A point without a bias of its own takes the mean of the other markers' in that eye");
  f->Add("bias_fade_rad", &C::bias_fade_rad,
         "Beyond that, the bias falls by e every this much further [rad]; 0 = never fades",
         Range{0.0, 10.0});
}
}  // namespace cubreach::config
