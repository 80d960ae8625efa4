#pragma once

/// @file
/// The feature estimator that lets the servo run at control rate, not camera rate: between
/// frames the hand's features are predicted by the feature model from the encoders; each new
/// frame corrects them at its capture time (not at its arrival time: vision takes tens of
/// milliseconds, and the arm has moved meanwhile):
///
///   s̃(t) = s_model(q(t)) + w(q(t)) b,   b ← w(q(t_c)) b + β (s_measured(t_c) − s_model(q(t_c)) − w
///   b)
///
/// per marker and eye, with q(t_c) interpolated from a short history of the joint readings.
/// A bias corrects the model (or the measurement) where it was measured: w fades it as the arm
/// moves away from the joints q_b of that point's last accepted measurement,
/// w = exp(−max(0, ‖q − q_b‖ − d₀)/s), so that a marker that went out of sight (the palm turns
/// away from the eyes as the hand comes over the ball) does not carry an old offset along;
/// where its own bias has faded, the mean bias of the markers seen in that eye stands in.
/// A measurement farther than `gate_px` from its prediction is rejected as an outlier (a wrong
/// blob), once that marker's bias has been initialised by an accepted one.
///
/// Real-time safe: the joint history is a fixed ring, everything is fixed size.

#include <array>
#include <cstdint>

#include "control/feature_model.h"
#include "control/joint_history.h"
#include "control/servo/broyden.h"
#include "core/config_schema.h"

namespace cubreach::control {

struct EstimatorConfig {
  double bias_rate{0.7};     ///< β: fraction of the innovation taken per frame, (0, 1]
  double gate_px{30.0};      ///< reject a point this far from its prediction (after the first)
  double max_age_s{0.5};     ///< ignore frames older than this (capture time vs now)
  double max_bias_px{40.0};  ///< a bias beyond this resets the marker (model badly off)
  /// d₀: joint distance (6 modelled joints, Euclidean) over which a bias holds in full [rad]
  double bias_hold_rad{0.2};
  /// s: beyond d₀ the bias falls by e every this much further [rad]; 0 = never fades
  double bias_fade_rad{0.1};
  /// A point whose own bias has faded (or that was never seen) takes the weighted mean of the
  /// other markers' biases in the same eye.
  bool share_bias{true};
};

/// Measured points of one frame.
struct FeatureMeasurement {
  std::int64_t capture_ns{0};
  FeatureVector features{FeatureVector::Zero()};
  FeatureMask valid{};  ///< per feature (u and v of a point are valid together)
};

/// Copyable value type; one thread (the control loop).
class FeatureEstimator {
 public:
  explicit FeatureEstimator(const EstimatorConfig& config = {}) : config_(config) { ResetBias(); }

  const EstimatorConfig& config() const { return config_; }
  /// Forgets the biases and the joint history.
  void Reset();
  /// Forgets the biases only (e.g. the model was swapped).
  void ResetBias();

  /// Records the joints read at `stamp_ns` (call every cycle, before Correct/Estimate).
  void RecordJoints(std::int64_t stamp_ns, const JointVector& q);
  /// The joints at `t_ns`, interpolated in the history (clamped to its ends); false when the
  /// history is empty.
  bool JointsAt(std::int64_t t_ns, JointVector* q) const { return history_.At(t_ns, q); }

  /// Corrects the biases with a frame, evaluating `model` at the joints of its capture time.
  /// Returns the number of points accepted; `q_capture` (optional) gets those joints.
  int Correct(const FeatureMeasurement& measurement, std::int64_t now_ns, FeatureModel* model,
              JointVector* q_capture = nullptr);

  /// s̃ = s_model + w b from the model's prediction `predicted` at the current joints `q`.
  void Estimate(const FeatureVector& predicted, const JointVector& q,
                FeatureVector* estimate) const;

  /// The biases as last corrected (without the fade to the current joints).
  const FeatureVector& bias() const { return bias_; }
  /// The fade w of point (marker, eye)'s bias at joints q.
  double BiasWeight(int marker, int eye, const JointVector& q) const;
  /// Per point (marker, eye): a measurement has been accepted at least once.
  bool point_initialised(int marker, int eye) const {
    return initialised_[static_cast<std::size_t>(2 * marker + eye)];
  }
  std::int64_t accepted() const { return accepted_; }
  std::int64_t rejected() const { return rejected_; }
  /// Innovation RMS of the last correction [px] (before the bias update).
  double last_innovation_rms_px() const { return last_innovation_rms_; }

 private:
  EstimatorConfig config_;
  JointHistory<kNumModelJoints> history_;  // 0.5 s at 1 kHz
  FeatureVector bias_{FeatureVector::Zero()};
  std::array<bool, 2 * kNumMarkers> initialised_{};
  std::array<JointVector, 2 * kNumMarkers> q_bias_{};  // joints of each point's last correction
  std::int64_t accepted_{0}, rejected_{0};
  double last_innovation_rms_{0.0};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::EstimatorConfig> {
  static void Describe(Fields<control::EstimatorConfig>* f);
};
}  // namespace cubreach::config
