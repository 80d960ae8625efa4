#pragma once

/// @file
/// Motor babbling (D3.5 §2): the arm visits poses spread over a safe joint box, and at each one
/// the hand markers' image positions are captured from the vision detections, with the head
/// held still (or, with head_range_deg, still at a head posture drawn for the pose). The Babbler is a real-time component: the controller calls Cycle() once per
/// control cycle (BABBLE mode) with the arm and head state and the latest detections; Cycle
/// returns the arm's position set-points and reference speeds when a new move starts, and puts
/// each capture into a preallocated ring that a non-real-time thread drains (TryPopCapture, then
/// DatasetWriter::Append). Cycle never allocates, locks, blocks, throws or logs.
///
/// One pose: move (position mode, reference speeds scaled so that every joint arrives at the
/// same time) → arrived (within arrive_tolerance of the target and slow, or still once the move
/// should have ended: then it is captured where it stopped, e.g. against the table; given up when
/// still moving move_timeout later) → settle (every
/// joint slower than settle_speed for settle_s) → capture (the first stereo detection whose both
/// images were taken after settling; each marker kept only if it passes the quality gate).
/// The joint angles recorded are the measured ones, not the targets.
///
/// Contact: while a move runs, each joint's measured angle is compared with where it should be:
/// the set-point last sent to it (BabblerInput::arm_setpoint, when the caller's commands pass a
/// limiter that ramps them), else its reference at the move's speed (capped by the joint's
/// max_velocity) from where the move began. A joint further behind than contact_error_deg (the hand met the table, the ball, a person) is a contact:
/// the arm is sent back, at the move's speeds, to where the move began (a posture it was just
/// in), the pose is given up, and babbling goes on with the next one. The contacts, and the
/// last one's joint and error, are in stats().
///
/// Poses come from a Sobol' sequence (or seeded uniform samples) scaled to the joint box; the box
/// is clipped to the arm's limits less limit_margin, so no set-point ever crosses a limit.
/// Optionally a feature model (a previous forward model, or the simulator's oracle) predicts where
/// the markers would appear and poses that would put fewer than min_markers_in_view of them in
/// both images are skipped without moving. With a workspace guard (control/safety/
/// workspace_guard.h), a pose whose straight path from where the arm is would bring it too
/// close to the table or the body is skipped without moving, too.

#include <array>
#include <atomic>
#include <cstdint>
#include <span>
#include <vector>

#include "control/babbling/sobol.h"
#include "control/dataset.h"
#include "control/feature_model.h"
#include "control/safety/workspace_guard.h"
#include "core/config_schema.h"
#include "hal/joint_group.h"
#include "rt/spsc_ring.h"
#include "vision/detection.h"

namespace cubreach::control {

/// When a marker detection is good enough to learn from. Markers cut by the image border or
/// half hidden by the hand give a biased centre; these figures reject them.
struct MarkerQualityGate {
  int min_area_px{12};             ///< smaller blobs are too noisy
  int min_boundary_points{12};     ///< boundary points the ellipse fit used
  double max_fit_rms_px{0.35};     ///< RMS distance of the boundary points to the ellipse
  double max_border_fraction{0.0};  ///< share of the boundary on the image border
  double min_inlier_fraction{0.9};  ///< share of the boundary the robust fit kept
  double max_axis_ratio{1.6};       ///< semi-major / semi-minor (a sphere images nearly round)
};

/// True when `d` is found and passes `gate`. Real-time safe.
bool PassesGate(const vision::Detection& d, const MarkerQualityGate& gate) noexcept;

/// Fills capture->markers[0 … marker_objects.size()) from `detections`: marker m is vision
/// object marker_objects[m] (an index into the pipeline's objects), seen in an eye when its
/// detection there passes `gate`. Sets num_markers and capture_ns (the later eye's). Real-time
/// safe.
void ExtractMarkers(const vision::StereoDetections& detections,
                    std::span<const int> marker_objects, const MarkerQualityGate& gate,
                    Capture* capture) noexcept;

enum class BabblingSampling { kSobol, kUniform };

/// Babbling settings. Angles in degrees here (the keys say so), radians everywhere in code.
struct BabblingConfig {
  /// The joint box for q0 … q5 (board order: shoulder pitch, roll, yaw, elbow, wrist
  /// pronosupination, wrist pitch) [deg]. The defaults keep the right hand above the table and
  /// in view of both eyes at the default scenario's head pose, inside the iCub's limits less the
  /// margin, and hold the palm's pose over the demo's ball with room on every side;
  /// docs/forward-model.md says how they were chosen.
  std::array<double, kNumModelJoints> box_min_deg{-33.0, 37.0, 28.0, 70.0, 18.0, -35.0};
  std::array<double, kNumModelJoints> box_max_deg{-13.0, 57.0, 53.0, 90.0, 45.0, -5.0};
  /// The box is clipped to each joint's limits less this margin [deg].
  double limit_margin_deg{5.0};
  /// Where the wrist yaw (the seventh joint, not a model input) is held [deg].
  double wrist_yaw_deg{0.0};
  BabblingSampling sampling{BabblingSampling::kSobol};
  /// Seeds the uniform samples (Sobol' points are deterministic).
  std::uint64_t seed{1};
  /// Poses in a session (a resumed session counts from its start index).
  int num_poses{2000};
  /// Reference speed of the joint with the longest move; the others are slowed so that all
  /// arrive together [deg/s].
  double reference_speed_deg_s{80.0};
  double min_reference_speed_deg_s{2.0};
  double arrive_tolerance_deg{0.5};
  /// A move still under way this long after it should have ended is given up [s]. A move that
  /// stopped short of its target once it should have ended is captured where it stopped.
  double move_timeout_s{2.0};
  /// A joint this far behind its set-point while moving is a contact: back off, next pose
  /// [deg]; 0 = off. Free motion lags by the position loop and the acceleration ramp (≈ 3° at
  /// 80°/s in the simulator).
  double contact_error_deg{10.0};
  double settle_s{0.08};
  double settle_speed_deg_s{0.5};
  /// Giving up on a pose that yields no usable frame [s].
  double capture_timeout_s{1.0};
  /// Skip poses whose markers the predictor would put outside the images (needs a predictor).
  bool predicted_in_view{false};
  int min_markers_in_view{3};
  double view_margin_px{6.0};
  /// Candidates tried per cycle when skipping poses predicted out of view.
  int max_skips_per_cycle{32};
  /// A capture with fewer markers seen (in either eye) is not recorded.
  int min_markers_seen{1};
  /// Vision object index (PipelineConfig::objects) of each hand marker, in marker order.
  std::vector<int> marker_objects{1, 2, 3, 4, 5};
  MarkerQualityGate gate{};
  /// The head must stay within this of its posture for the pose (where it was when babbling
  /// started, or the pose's head target) [deg]; captures wait while it is not.
  double head_tolerance_deg{0.3};
  /// With the head moving: each pose also sends the head to a posture drawn uniformly within ±
  /// this of where babbling started, per head joint (board order: neck pitch, roll, yaw, eyes
  /// tilt, version, vergence) [deg], so that the data cover the head postures a reach's gaze
  /// takes; the dataset is then a version-2 one (the head in every row). All 0: the head is held.
  std::array<double, 6> head_range_deg{};
  /// The head's set-point speed towards a pose's head target [deg/s].
  double head_speed_deg_s{30.0};
  /// Each pose also turns the head to look at the hand there (a HandGazeAim: the hand's
  /// position from the arm's known kinematics, the posture from the gaze's law), so that the
  /// markers stay in view over a box larger than one head posture sees; head_range_deg then
  /// spreads the postures around that one. A version-2 dataset.
  bool gaze_follows_hand{false};

  /// True when the head moves while babbling (head_range_deg or gaze_follows_hand).
  bool head_moves() const;
};

/// Where the head should look for the hand at an arm posture (BabblingConfig::
/// gaze_follows_hand). Implemented by control::KinematicHandGaze (control/gaze/hand_gaze.h).
class HandGazeAim {
 public:
  HandGazeAim() = default;
  HandGazeAim(const HandGazeAim&) = delete;
  HandGazeAim& operator=(const HandGazeAim&) = delete;
  virtual ~HandGazeAim() = default;
  /// The head posture (board order [rad]) that looks at the hand with the arm at `arm` (7,
  /// board order [rad]), found from `head`. Real-time safe.
  virtual std::array<double, 6> HeadFor(std::span<const double, 7> arm,
                                        const std::array<double, 6>& head) const noexcept = 0;
  /// `head` within the box the head may go to: a posture spread by head_range_deg around one
  /// at the box's edge would otherwise be one the head never reaches. Real-time safe.
  virtual std::array<double, 6> Clamp(const std::array<double, 6>& head) const noexcept = 0;
};

/// What the controller gives Cycle. Spans are read during the call only.
struct BabblerInput {
  std::int64_t now_ns{0};
  std::span<const double> arm_position;   ///< 7 arm joints, board order [rad]
  std::span<const double> arm_velocity;   ///< 7 [rad/s]
  std::span<const double> head_position;  ///< 6 head joints [rad]
  /// The latest detections (null when there are none yet); the same object may come again.
  const vision::StereoDetections* detections{nullptr};
  /// The 7 set-points the arm was last sent after the caller's limiter [rad] (empty: the
  /// babbler's commands reach the boards as they are).
  std::span<const double> arm_setpoint;
};

/// What Cycle asks of the arm. When new_target is set, write reference_speed (SetReferenceVelocities)
/// and then position (WritePositions) in position mode; otherwise leave the arm alone.
struct ArmCommand {
  bool new_target{false};
  std::array<double, 7> position{};         ///< [rad], inside the limits less the margin
  std::array<double, 7> reference_speed{};  ///< [rad/s]
  /// With BabblingConfig::head_moves(): the head's posture for the new pose [rad], to be reached
  /// at head_speed_deg_s. Set with new_target.
  bool new_head_target{false};
  std::array<double, 6> head_position{};
};

/// Writes `command` to `arm` when it has a new target (real-time safe as the HAL is).
hal::Status ApplyArmCommand(const ArmCommand& command, hal::JointGroup* arm) noexcept;

enum class BabblerPhase : int { kIdle, kMoving, kSettling, kCapturing, kDone };
const char* ToString(BabblerPhase phase);

/// Counters, readable from any thread while babbling runs.
struct BabblerStats {
  std::int64_t next_index{0};      ///< the pose index being visited (or next)
  std::int64_t poses_visited{0};   ///< since Start
  std::int64_t captures{0};        ///< queued for the writer
  std::int64_t skipped_out_of_view{0};
  std::int64_t skipped_unsafe{0};  ///< the guard refused the path to the pose
  std::int64_t empty{0};           ///< captured but fewer than min_markers_seen markers passed
  std::int64_t unreached{0};       ///< the move timed out; captured where the arm stopped
  std::int64_t timeouts{0};        ///< no usable frame (or the arm never stopped): skipped
  std::int64_t head_waits{0};      ///< cycles a capture waited for the head
  std::int64_t ring_full{0};       ///< cycles a capture waited for space in the ring
  std::int64_t contacts{0};        ///< moves stopped by a contact (backed off, pose given up)
  int last_contact_joint{-1};      ///< the joint furthest behind at the last contact
  double last_contact_error_deg{0.0};  ///< how far behind it was [deg]
};

/// Not copyable or movable (atomics, a large ring): hold it by unique_ptr. Cycle and Start from
/// the real-time thread; TryPopCapture from one other thread; stats() and phase() from any.
class Babbler {
 public:
  static constexpr std::size_t kRingCapacity = 256;

  /// Checks `config` against the arm's limits (7, board order): std::invalid_argument naming
  /// the key when the clipped box is empty for a joint, the wrist yaw is outside its limits less
  /// the margin, marker_objects is empty or too long, or a value is out of range. `predictor`
  /// (may be null; not owned) and `cameras` (left, right) are used by predicted_in_view;
  /// `hand_gaze` (not owned) by gaze_follows_hand, which refuses a null one; `guard` (may be
  /// null; not owned) checks each pose's path.
  Babbler(const BabblingConfig& config, std::span<const hal::JointLimits> arm_limits,
          FeatureModel* predictor = nullptr,
          std::array<hal::CameraIntrinsics, 2> cameras = {},
          const HandGazeAim* hand_gaze = nullptr, const WorkspaceGuard* guard = nullptr);
  Babbler(const Babbler&) = delete;
  Babbler& operator=(const Babbler&) = delete;

  const BabblingConfig& config() const { return config_; }
  /// The effective joint box [rad] (the configured one clipped to the limits less the margin).
  const JointVector& box_min() const { return box_min_; }
  const JointVector& box_max() const { return box_max_; }
  double wrist_yaw() const { return wrist_yaw_; }

  /// Starts (or restarts) babbling at pose `first_index` of the sequence (e.g. a dataset's
  /// next_pose() to resume) for `num_poses` poses (negative: config().num_poses). Real-time
  /// safe.
  void Start(std::int64_t first_index = 0, std::int64_t num_poses = -1) noexcept;
  /// Back to idle (the arm stays where it is). Real-time safe.
  void Stop() noexcept;

  /// One control cycle. Real-time safe. Returns the phase after the cycle.
  BabblerPhase Cycle(const BabblerInput& input, ArmCommand* command) noexcept;

  /// The joint targets of pose `index` (6 model joints) [rad]. Real-time safe for Sobol' (a seek
  /// per call: O(32 · 6)).
  JointVector PoseAt(std::int64_t index) const noexcept;

  /// Writer side: takes the oldest capture. Any one non-real-time thread.
  bool TryPopCapture(Capture* capture) { return ring_.TryPop(capture); }

  BabblerPhase phase() const { return phase_.load(std::memory_order_acquire); }
  bool done() const { return phase() == BabblerPhase::kDone; }
  BabblerStats stats() const;
  /// Fraction of the session's poses visited, in [0, 1]: 0 before the first Start.
  double progress() const;

 private:
  bool NextTarget(const BabblerInput& input, ArmCommand* command) noexcept;
  /// A straight line in joint space from where the arm is to target_ (clamped to the limits
  /// less the margin): the command, move_start_, move_speed_ and move_duration_s_.
  void MoveToTarget(const BabblerInput& input, ArmCommand* command) noexcept;
  /// The joint furthest behind where it should be in a move `elapsed_s` old, and by how much
  /// [rad].
  double WorstLag(const BabblerInput& input, double elapsed_s, int* joint) const noexcept;
  bool InView(const JointVector& q) noexcept;
  void Bump(std::atomic<std::int64_t>& counter) noexcept {
    counter.store(counter.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

  BabblingConfig config_;
  FeatureModel* predictor_{nullptr};
  std::array<hal::CameraIntrinsics, 2> cameras_{};
  const HandGazeAim* hand_gaze_{nullptr};
  const WorkspaceGuard* guard_{nullptr};
  JointVector box_min_{JointVector::Zero()};
  JointVector box_max_{JointVector::Zero()};
  std::array<double, 7> limit_min_{};
  std::array<double, 7> limit_max_{};
  double wrist_yaw_{0.0};
  std::vector<int> marker_objects_;

  // Real-time state.
  SobolSequence sobol_{kNumModelJoints};
  std::int64_t index_{0};
  std::int64_t end_index_{0};
  std::int64_t first_index_{0};
  std::array<double, 7> target_{};
  std::int64_t phase_start_ns_{0};
  std::int64_t settle_start_ns_{0};
  std::int64_t capture_after_ns_{0};
  double move_duration_s_{0.0};
  std::array<double, 7> move_start_{};  // the measured posture the move began at
  std::array<double, 7> move_speed_{};  // its reference speeds, as fast as the joints go
  std::array<double, 7> max_velocity_{};  // the joints' limits [rad/s] (0: none given)
  bool backing_off_{false};             // the move is the way back after a contact
  bool unreached_{false};
  bool head_ref_valid_{false};
  std::array<double, 6> head_ref_{};     // where the head was when babbling started
  std::array<double, 6> head_target_{};  // the pose's head posture (head_ref_ when held)
  FeatureVector predicted_{FeatureVector::Zero()};
  Capture pending_{};
  bool pending_valid_{false};
  std::atomic<BabblerPhase> phase_{BabblerPhase::kIdle};

  std::atomic<std::int64_t> next_index_{0};
  // The session's [first, end) for progress() on other threads.
  std::atomic<std::int64_t> session_first_{0};
  std::atomic<std::int64_t> session_end_{0};
  std::atomic<std::int64_t> poses_visited_{0};
  std::atomic<std::int64_t> captures_{0};
  std::atomic<std::int64_t> skipped_{0};
  std::atomic<std::int64_t> skipped_unsafe_{0};
  std::atomic<std::int64_t> empty_{0};
  std::atomic<std::int64_t> unreached_count_{0};
  std::atomic<std::int64_t> timeouts_{0};
  std::atomic<std::int64_t> head_waits_{0};
  std::atomic<std::int64_t> ring_full_{0};
  std::atomic<std::int64_t> contacts_{0};
  std::atomic<int> last_contact_joint_{-1};
  std::atomic<double> last_contact_error_{0.0};

  rt::SpscRing<Capture, kRingCapacity> ring_;
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct EnumNames<control::BabblingSampling> {
  static constexpr std::array<std::pair<control::BabblingSampling, std::string_view>, 2> kNames{{
      {control::BabblingSampling::kSobol, "sobol"},
      {control::BabblingSampling::kUniform, "uniform"},
  }};
};
template <>
struct Schema<control::MarkerQualityGate> {
  static void Describe(Fields<control::MarkerQualityGate>* f);
};
template <>
struct Schema<control::BabblingConfig> {
  static void Describe(Fields<control::BabblingConfig>* f);
};
}  // namespace cubreach::config
