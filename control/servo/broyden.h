#pragma once

/// @file
/// Broyden's rank-one update of an image Jacobian from observed motion (Jägersand, Hosoda &
/// Asada's uncalibrated visual servoing):
///
///   J ← J + β (Δs − J Δq) Δqᵀ / (Δqᵀ Δq)
///
/// between two observations (q, s) taken at camera frames. Three pieces:
///  - BroydenModel: a FeatureModel that *is* the linear estimate s(q) = s_a + J (q − q_a),
///    re-anchored on every observation — the "Broyden-only" servo of the benchmark, which knows
///    nothing of the robot but what it sees;
///  - BroydenCorrection: an additive correction ΔJ to another model's Jacobian (the learned
///    one), updated from the residual motion the model did not predict;
///  - JacobianProbe: the initial Jacobian for BroydenModel, by moving one joint at a time a few
///    degrees and differencing the features seen after each move.
///
/// All three are real-time safe (fixed size, no allocation).

#include <array>
#include <cstdint>

#include "control/feature_model.h"
#include "core/config_schema.h"

namespace cubreach::control {

/// Which features of a FeatureVector were measured.
using FeatureMask = std::array<bool, kNumFeatures>;

struct BroydenConfig {
  double rate{0.8};            ///< β in (0, 1]
  double min_step_deg{0.3};    ///< |Δq| below this gives no update (noise would dominate)
  double probe_step_deg{4.0};  ///< JacobianProbe's move per joint
  double probe_settle_s{0.35};  ///< wait after each probe move before a frame counts
};

/// Not copyable (FeatureModel). Predict, Reset and Observe are real-time safe.
class BroydenModel final : public FeatureModel {
 public:
  explicit BroydenModel(const BroydenConfig& config = {}) : config_(config) {}

  std::string_view name() const override { return "broyden"; }
  void Predict(const JointVector& q, FeatureVector* features, FeatureJacobian* jacobian) override;

  /// Starts from Jacobian `J` with features `s` seen at joints `q` (every feature valid).
  void Reset(const FeatureJacobian& J, const JointVector& q, const FeatureVector& s);
  /// A frame's features (`valid` marks the measured ones) at the joints of its capture time:
  /// updates J from the motion since the last update point, re-anchors the prediction.
  void Observe(const JointVector& q, const FeatureVector& s, const FeatureMask& valid);

  bool initialised() const { return initialised_; }
  const FeatureJacobian& jacobian() const { return J_; }
  std::int64_t updates() const { return updates_; }

 private:
  BroydenConfig config_;
  FeatureJacobian J_{FeatureJacobian::Zero()};
  JointVector q_anchor_{JointVector::Zero()};
  FeatureVector s_anchor_{FeatureVector::Zero()};
  JointVector q_update_{JointVector::Zero()};
  FeatureVector s_update_{FeatureVector::Zero()};
  FeatureMask update_valid_{};
  bool initialised_{false};
  std::int64_t updates_{0};
};

/// Copyable value type. A correction ΔJ added to a model's Jacobian.
class BroydenCorrection {
 public:
  explicit BroydenCorrection(const BroydenConfig& config = {}) : config_(config) {}
  void Reset();
  /// An observation: measured features (mask `valid`) at joints q, and the model's Jacobian
  /// there. Real-time safe.
  void Observe(const JointVector& q, const FeatureVector& s, const FeatureMask& valid,
               const FeatureJacobian& model_jacobian);
  const FeatureJacobian& delta() const { return delta_; }
  std::int64_t updates() const { return updates_; }

 private:
  BroydenConfig config_;
  FeatureJacobian delta_{FeatureJacobian::Zero()};
  JointVector q_last_{JointVector::Zero()};
  FeatureVector s_last_{FeatureVector::Zero()};
  FeatureMask last_valid_{};
  bool has_last_{false};
  std::int64_t updates_{0};
};

/// Copyable value type. Moves q0 → q0 + δe₀ → q0 + δe₀ + δe₁ → …, one joint per phase, each
/// δ signed away from the nearer limit, and takes the features of the first frame captured
/// `probe_settle_s` after each move was commanded.
class JacobianProbe {
 public:
  explicit JacobianProbe(const BroydenConfig& config = {}) : config_(config) {}

  /// Starts at `q0` (the current command) at time `now_s`; `lo`/`hi` bound the moves.
  void Start(const JointVector& q0, const JointVector& lo, const JointVector& hi, double now_s);
  /// A frame captured at `capture_s` with features `s` (mask `valid`), delivered at `now_s`
  /// (the next move is commanded then). Returns true once the last joint has been probed.
  /// Real-time safe.
  bool Observe(double now_s, double capture_s, const FeatureVector& s, const FeatureMask& valid);
  /// The set-point to hold now.
  const JointVector& command() const { return command_; }
  bool running() const { return phase_ >= 0 && !done_; }
  bool done() const { return done_; }
  /// The estimate (columns of features unseen in either frame of a pair are 0 there).
  const FeatureJacobian& jacobian() const { return J_; }
  /// The last frame's features (unseen ones from the frame before) and joints.
  const FeatureVector& last_features() const { return s_last_; }
  const JointVector& last_joints() const { return command_; }

 private:
  BroydenConfig config_;
  JointVector command_{JointVector::Zero()};
  JointVector delta_{JointVector::Zero()};
  FeatureJacobian J_{FeatureJacobian::Zero()};
  FeatureVector s_last_{FeatureVector::Zero()};
  FeatureMask last_valid_{};
  double phase_start_s_{0.0};
  int phase_{-1};  // −1 idle; 0 = reference frame at q0; 1 … 6 = joint phase − 1 moved
  bool done_{false};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::BroydenConfig> {
  static void Describe(Fields<control::BroydenConfig>* f);
};
}  // namespace cubreach::config
