#pragma once

/// @file
/// The head controller that looks at the ball: neck and eyes turn until the ball is centred in
/// both eyes, then the ball's position is triangulated (averaged over the frames while
/// centred) with the eye poses from the head kinematics and the encoders at each frame's
/// capture time.
///
/// Law (image-based, like the arm's servo, but with the head's exact kinematics): the ball's
/// image points s = (u_L, v_L, u_R, v_R) are predicted every cycle by projecting its estimated
/// position into the eyes at the current head encoders (so the loop runs at control rate), and
///
///   Δq = g·Δt · [ J#(s* − s) + (I − J#J) · k_rest (q_rest − q) ]
///
/// with s* the image centres, J = ∂s/∂q_head (4 × 6; neck roll held), J# its damped pseudo-
/// inverse, and a secondary task in J's null space that brings the eyes back to the middle of
/// their range (tilt and version → rest) so that the neck carries the gaze, as people do. The
/// vergence is what makes the ball centred in both eyes at once.
///
/// Each frame corrects the estimate: seen in both eyes, the ball is triangulated; seen in one,
/// it is put on that eye's viewing ray at the last known range.
///
/// Real-time safe after Configure (fixed size, no allocation).

#include <array>
#include <cstdint>

#include "control/gaze/stereo_rig.h"
#include "core/config_schema.h"
#include "kinematics/frames.h"

namespace cubreach::control {

using HeadVector = Eigen::Matrix<double, kinematics::kHeadJoints, 1>;

enum class GazeStatus : std::uint8_t {
  kIdle,
  kSearching,  ///< the ball has not been seen (or not for lost_after_s): the head holds
  kTracking,   ///< turning towards it
  kCentred,    ///< centred in both eyes for centred_hold_s
};
const char* ToString(GazeStatus status);

struct GazeConfig {
  double gain_per_s{4.0};            ///< image-error gain [1/s]
  double damping_px{20.0};           ///< λ of the damped pseudo-inverse [px/rad]
  double rest_gain_per_s{1.0};       ///< secondary task: eyes back to rest [1/s]
  double eyes_tilt_rest_deg{-10.0};  ///< where the eyes rest in the head (mid-range)
  double eyes_version_rest_deg{0.0};
  double max_velocity_deg_s{60.0};
  double centred_px{1.5};       ///< |error| in each eye below this counts as centred [px]
  double centred_hold_s{0.3};   ///< for this long
  double default_range_m{0.5};  ///< range assumed for a ball seen by one eye before any stereo
  double lost_after_s{1.0};     ///< unseen this long: searching again
  int average_frames{10};       ///< centred frames averaged into the ball's position (≤ 32)
  bool sphere_centre{true};     ///< correct the ellipse centre to the sphere centre's image
};

/// The ball's image in one frame of the tracked object (already reduced to points).
struct BallObservation {
  std::int64_t capture_ns{0};
  std::array<bool, 2> seen{false, false};
  StereoPoint uv{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  HeadVector head{HeadVector::Zero()};  ///< head encoders at capture time
};

/// Copyable value type; one thread (the control loop).
class GazeController {
 public:
  static constexpr int kMaxAverage = 32;

  GazeController() = default;

  /// `lo`/`hi`: the head's allowed box (board order, normally the safety limiter's box).
  /// Throws std::invalid_argument for bad gains or an inverted box.
  void Configure(const kinematics::IcubKinematics& kinematics,
                 const std::array<double, kinematics::kTorsoJoints>& torso,
                 const hal::CameraIntrinsics& intrinsics, const HeadVector& lo,
                 const HeadVector& hi, const GazeConfig& config);
  const GazeConfig& config() const { return config_; }
  /// Throws std::invalid_argument for bad gains (see Configure).
  static void Validate(const GazeConfig& config);
  /// New gains between two frames (a daemon reload): what is known of the ball and the
  /// centred state are kept; another average_frames starts the average afresh. Real-time
  /// safe; call Validate first.
  void Retune(const GazeConfig& config);

  /// Starts looking (forgets the centred state, keeps what is known of the ball).
  void Start(double now_s);
  void Stop() { status_ = GazeStatus::kIdle; }
  /// Forgets the ball too.
  void Reset();

  /// A frame's ball observation (delivered at `now_s`). Real-time safe.
  void Observe(const BallObservation& observation, double now_s);

  /// One cycle: the next head command from the measured head joints and the last command.
  GazeStatus Step(double now_s, double dt_s, const HeadVector& q_measured,
                  const HeadVector& q_command, HeadVector* q_next);

  /// The head posture (within the box) that looks at `p_Root` as the law would settle, found
  /// from `from` by a few Newton steps of it (no rate cap, nothing moves): e.g. where to turn
  /// the head for the hand at a babbling pose. Real-time safe (twelve steps, fixed size).
  HeadVector PostureLookingAt(const Eigen::Vector3d& p_Root, const HeadVector& from) const;

  GazeStatus status() const { return status_; }
  /// The head's box (board order [rad]).
  const HeadVector& lo() const { return lo_; }
  const HeadVector& hi() const { return hi_; }
  bool ball_known() const { return ball_known_; }
  /// The ball's latest position estimate in the root frame.
  const Eigen::Vector3d& p_RootBall() const { return p_RootBall_; }
  /// The last stereo triangulation.
  const Triangulation& last_triangulation() const { return last_; }
  /// Mean and spread (RMS distance from the mean) of the triangulations while centred.
  bool centred_estimate(Eigen::Vector3d* mean, double* spread_m, int* frames) const;
  /// The centred estimate as it was the last time the gaze was centred (since Start): what the
  /// head saw when it was still and on the ball. It outlives the frames after it — the head
  /// turning away to a reach's view, a frame that put the ball off centre — which triangulate
  /// the ball only as well as their stamps match the head's encoders.
  bool fixation_estimate(Eigen::Vector3d* mean, double* spread_m, int* frames) const;
  /// Image error of the last frame in each eye [px] (−1 when unseen).
  const std::array<double, 2>& frame_error_px() const { return frame_error_px_; }
  /// The predicted image points at the last step.
  const StereoPoint& predicted() const { return predicted_; }

 private:
  /// The law's head velocity to look at `p_Root` from the measured and commanded postures, and
  /// the point's predicted images; false when it is behind an eye.
  bool Velocity(const HeadVector& q_measured, const HeadVector& q_command,
                const Eigen::Vector3d& p_Root, double gain, double rest_gain, HeadVector* velocity,
                StereoPoint* predicted) const;

  kinematics::IcubKinematics kinematics_{};
  std::array<double, kinematics::kTorsoJoints> torso_{};
  hal::CameraIntrinsics intrinsics_{};
  HeadVector lo_{HeadVector::Zero()}, hi_{HeadVector::Zero()};
  GazeConfig config_{};
  GazeStatus status_{GazeStatus::kIdle};
  bool ball_known_{false};
  bool stereo_known_{false};
  Eigen::Vector3d p_RootBall_{0, 0, 0};
  Triangulation last_{};
  double last_seen_s_{-1e9};
  double centred_since_s_{-1.0};
  std::array<double, 2> frame_error_px_{-1.0, -1.0};
  StereoPoint predicted_{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  std::array<Eigen::Vector3d, kMaxAverage> samples_{};
  int num_samples_{0};
  int next_sample_{0};
  bool has_fixation_{false};
  Eigen::Vector3d fixation_mean_{0, 0, 0};
  double fixation_spread_m_{0.0};
  int fixation_frames_{0};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::GazeConfig> {
  static void Describe(Fields<control::GazeConfig>* f);
};
}  // namespace cubreach::config
