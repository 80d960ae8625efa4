#pragma once

/// @file
/// Image-based visual servoing, D3.5's law
///
///   θ(t) = θ(t−1) + J#(θ) · α(t) · (x_target − x̃(t−1))
///
/// in image space: x̃ are the estimated image features of the hand markers (both eyes), J the
/// image Jacobian ∂x/∂θ from the feature model (learned, oracle, or a Broyden estimate), J# its
/// damped-least-squares pseudo-inverse Jᵀ(J Jᵀ + λ²)⁻¹ (computed as (JᵀWJ + λ²I)⁻¹JᵀW with
/// per-feature weights W, which selects the features a task controls), and α(t) = g(t)·Δt a
/// scheduled gain: g ramps from gain_start to gain_end after each start, so the arm starts
/// smoothly. The step is clamped to a joint speed (uniformly, so its direction is kept), and
/// a joint within `limit_margin` of its limit is not driven further towards it: its column is
/// taken out and the step recomputed with the others (so the others make up for it).
///
/// Convergence: the largest image distance of any controlled point (marker, eye) below
/// `converged_px` for `converged_hold_s`. Failure: no progress (the error did not shrink by
/// `progress_min_fraction` within `progress_window_s`) — reported as out of reach when joints
/// were held at their limits meanwhile, as no progress otherwise — and time-out.
///
/// Real-time safe: fixed-size Eigen (20 × 6), no allocation, no exception, no virtual call.

#include <array>
#include <cstdint>

#include "control/feature_model.h"
#include "core/config_schema.h"

namespace cubreach::control {

enum class ServoStatus : std::uint8_t {
  kIdle,  ///< not started
  kRunning,
  kConverged,   ///< the target is reached (the servo keeps holding it if stepped further)
  kNoProgress,  ///< stalled away from the target with no joint at a limit
  kOutOfReach,  ///< stalled with joints held at their limits: the target is not reachable
  kTimeout,     ///< timeout_s passed
  kFault,       ///< non-finite features, Jacobian or command
};
const char* ToString(ServoStatus status);
/// True for the final statuses (converged or failed).
inline bool Finished(ServoStatus s) {
  return s != ServoStatus::kIdle && s != ServoStatus::kRunning;
}

struct ServoConfig {
  double gain_start_per_s{1.0};     ///< α(t)/Δt right after a start [1/s]
  double gain_end_per_s{4.0};       ///< α(t)/Δt after the ramp [1/s]
  double gain_ramp_s{0.5};          ///< linear ramp from start to end gain [s]
  double damping_px{10.0};          ///< λ of the damped least squares [px/rad]
  double max_velocity_deg_s{30.0};  ///< cap on any joint's step speed [deg/s]
  double limit_margin_deg{2.0};     ///< a joint this close to its box edge is not driven further
  double converged_px{0.5};         ///< largest point error accepted as converged [px]
  double converged_hold_s{0.2};     ///< for this long [s]
  double progress_window_s{2.0};
  double progress_min_fraction{0.03};  ///< of the error, per window
  double timeout_s{30.0};
};

/// What a task asks: target features and per-feature weights (0 = not controlled). Features
/// with a `secondary` weight are servoed in the null space of the primary ones (e.g. the back
/// marker, to turn the palm towards the ball while the palm marker goes to its point); they do
/// not count for convergence.
struct ServoTarget {
  FeatureVector features{FeatureVector::Zero()};
  FeatureVector weights{FeatureVector::Zero()};
  FeatureVector secondary{FeatureVector::Zero()};
  /// Markers (bit m) whose four features (u_L, v_L, u_R, v_R) are taken as the stereo
  /// projection of one 3D point: their error and Jacobian rows are used projected by
  /// `stereo_projector[m]` onto the three directions a 3D point's motion spans there (see
  /// StereoPointProjector); their convergence is judged on the projected error too. A learnt
  /// model's four outputs need not agree on one point: its Jacobian then has a small fourth
  /// singular direction no motion of the hand has, along which the servo drifted and stalled
  /// short of the target near the box's edges.
  std::uint32_t stereo_points{0};
  std::array<Eigen::Matrix4d, kNumMarkers> stereo_projector{};
  /// The palm marker's four features with weight 1 (the ball task's basic form).
  static ServoTarget Point(int marker, const Eigen::Vector4d& uv);
  /// All twenty features with weight 1 (D3.5's Fig. 8–9 full-pose task).
  static ServoTarget Pose(const FeatureVector& features);
};

/// One cycle's inputs.
struct ServoInput {
  double dt_s{0.001};
  JointVector q_command{JointVector::Zero()};         ///< θ(t−1): the servo's last command
  FeatureVector features{FeatureVector::Zero()};      ///< x̃(t−1) [px]
  FeatureJacobian jacobian{FeatureJacobian::Zero()};  ///< ∂x/∂θ at θ [px/rad]
};

/// Copyable value type; one thread at a time.
class ImageServo {
 public:
  ImageServo() = default;

  /// Sets the gains and the joint box (the six modelled joints, normally the safety limiter's
  /// box). Throws std::invalid_argument for an inverted box or non-positive gains.
  void Configure(const ServoConfig& config, const JointVector& min_position,
                 const JointVector& max_position);
  const ServoConfig& config() const { return config_; }
  /// Throws std::invalid_argument for non-positive gains, speeds, tolerances or times.
  static void Validate(const ServoConfig& config);
  /// New gains between two steps (a daemon reload): a running task keeps its target, its
  /// elapsed time (so the α ramp goes on where it is) and its progress window. Real-time
  /// safe; call Validate first (an invalid config is not applied).
  void Retune(const ServoConfig& config);

  /// Starts a task from the commanded joints. Real-time safe.
  void Start(const ServoTarget& target);
  /// Replaces the target without restarting the gain ramp (e.g. the ball was seen again);
  /// a finished servo resumes running. Real-time safe.
  void UpdateTarget(const ServoTarget& target);
  void Stop() { status_ = ServoStatus::kIdle; }

  /// One cycle: the next command into `q_next`. Once finished, `q_next` holds the command
  /// unless converged, where it keeps correcting. Real-time safe.
  ServoStatus Step(const ServoInput& input, JointVector* q_next);

  ServoStatus status() const { return status_; }
  const ServoTarget& target() const { return target_; }
  /// Largest image distance of a controlled point at the last step [px].
  double max_error_px() const { return max_error_px_; }
  /// RMS over the controlled features at the last step [px].
  double rms_error_px() const { return rms_error_px_; }
  /// Time since Start [s] and cycles stepped since Start.
  double elapsed_s() const { return elapsed_s_; }
  std::int64_t steps() const { return steps_; }
  /// Steps and time at which convergence was first declared (−1 before).
  std::int64_t converged_steps() const { return converged_steps_; }
  double converged_s() const { return converged_s_; }
  /// Bit i: joint i was held at a limit at the last step.
  std::uint32_t limited_joints() const { return limited_; }
  /// The last step before clamping (J# e per second, [rad/s]) and after.
  const JointVector& last_step() const { return last_step_; }

  /// Largest point error and RMS of `features` against `target` (over weighted features).
  static void Errors(const ServoTarget& target, const FeatureVector& features, double* max_px,
                     double* rms_px);

 private:
  ServoConfig config_{};
  JointVector lo_{JointVector::Constant(-1e9)}, hi_{JointVector::Constant(1e9)};
  ServoTarget target_{};
  ServoStatus status_{ServoStatus::kIdle};
  double max_error_px_{0.0}, rms_error_px_{0.0};
  double elapsed_s_{0.0};
  std::int64_t steps_{0};
  std::int64_t converged_steps_{-1};
  double converged_s_{-1.0};
  double below_s_{0.0};  // time continuously below converged_px
  double window_start_s_{0.0};
  double window_start_error_{0.0};
  bool window_limited_{false};
  std::uint32_t limited_{0};
  JointVector last_step_{JointVector::Zero()};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::ServoConfig> {
  static void Describe(Fields<control::ServoConfig>* f);
};
}  // namespace cubreach::config
