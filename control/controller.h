#pragma once

/// @file
/// The real-time control cycle as one object, the same in the lock-step demo and under
/// rt::Loop in the daemon:
///
///   Cycle: the cycle's inputs (arm and head as read this cycle) → latest detections (triple
///   buffer) → predict (feature model) → estimate (bias-corrected features at control rate) →
///   servo / gaze / move, by mode → the commands (arm and head set-points, direct mode);
///   then whoever runs the cycle limits and writes them (control/safety/group_output.h) and
///   Publish: status (triple buffer), hints, telemetry (SPSC ring).
///
/// The controller calls no joint group: it is a function of the cycle's inputs, so that one
/// cycle function (cubreachd's DaemonCycle::Run, control/controller_cycle.h in the lock-step
/// rigs) reads and writes every group once.
///
/// Modes: idle (nothing commanded), hold (keep or go to a posture), babble (go to posture
/// targets with the head at the fixed pose and say when settled — the babbling engine captures
/// then), track (the gaze follows the ball until it is centred and triangulated), reach (head
/// to the fixed pose, then the image servo brings the hand to the ball's pre-grasp point or to
/// a full target pose).
///
/// Threads: Cycle() and Publish() on the real-time thread only; RequestMode, SetModel, PollStatus
/// and PopTelemetry from one non-real-time thread each (lock-free single-producer/single-consumer
/// exchanges); detections() is written by the vision thread. Everything is allocated in the
/// constructor; Cycle never allocates, locks, blocks, formats a log or throws.
///
/// What the daemon's supervisor needs: mode requests are values with an id that the status
/// echoes once applied (request_id) and once finished (done_id, with the outcome); the status
/// says which mode runs, its phase, and every failure as a code.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <vector>

#include "control/dataset.h"
#include "control/estimator.h"
#include "control/feature_model.h"
#include "control/gaze/gaze_controller.h"
#include "control/joint_history.h"
#include "control/safety/setpoint_limiter.h"
#include "control/safety/workspace_guard.h"
#include "control/servo/broyden.h"
#include "control/servo/image_servo.h"
#include "control/servo/reach_target.h"
#include "core/config_schema.h"
#include "hal/joint_group.h"
#include "kinematics/frames.h"
#include "rt/spsc_ring.h"
#include "rt/triple_buffer.h"
#include "vision/detection.h"

namespace cubreach::control {

class Babbler;
class ForwardModelAdapter;

/// A marker's two image points whose triangulation reprojects worse than this are taken for
/// two different blobs (or a marker half hidden in one eye) and not reported [px].
inline constexpr double kMaxMarkerReprojectionPx = 3.0;

enum class Mode : std::uint8_t { kIdle, kHold, kBabble, kTrack, kReach };
const char* ToString(Mode mode);

/// Where the servo's Jacobian comes from.
enum class JacobianSource : std::uint8_t {
  kModel,         ///< the feature model's analytic Jacobian (learned or oracle)
  kModelBroyden,  ///< the model's, plus a Broyden correction learned while reaching
  kBroyden,       ///< Broyden only: probed at the start, then rank-one updates (no model)
};
const char* ToString(JacobianSource source);

/// Where the head is while reaching.
enum class ReachHead : std::uint8_t {
  kFixed,  ///< back at fixed_head_deg, the pose the model was babbled with
  /// Where it is when the reach starts (where the gaze left it, looking at the ball), when the
  /// model can predict for that posture (FeatureModel::SetHead: a forward model carried through
  /// the eyes' kinematics, or the oracle); otherwise as kFixed.
  kCurrent,
};

enum class ReachKind : std::uint8_t {
  kBall,  ///< the palm marker to the ball's pre-grasp point (ReachTarget)
  kPose,  ///< all five markers to target points in both eyes (D3.5 Fig. 8–9)
};

/// Phase of the running mode.
enum class Phase : std::uint8_t {
  kNone,
  kMoving,       ///< hold/babble: going to the posture
  kSettled,      ///< hold/babble: there and still
  kHeadToFixed,  ///< reach: the head goes to the fixed pose first
  kProbing,      ///< reach, Broyden only: probing the initial Jacobian
  kServoing,     ///< reach: the image servo runs
  kDone,         ///< reach finished (see outcome) / track centred and triangulated
  kFailed,       ///< the request could not run (see outcome)
};
const char* ToString(Phase phase);

/// Why a request ended (or could not start).
enum class Outcome : std::uint8_t {
  kNone,
  kSucceeded,
  kNoModel,      ///< reach/babble needs a feature model (or Broyden)
  kNoBall,       ///< reach to the ball without a triangulated ball
  kBadTarget,    ///< the target projects behind an eye / is not finite
  kServoFailed,  ///< see servo status
  kHalError,     ///< a joint group refused a command or reported a fault
  kGuarded,      ///< the workspace guard stopped the arm short of the table or the body
  kContact,      ///< a joint fell behind its set-point by contact_error_deg: stopped where it was
};
const char* ToString(Outcome outcome);

/// What may change while the controller runs (a daemon reload): the servo's gains and α
/// schedule, the gaze's gains and the detection gates. Its schema's keys are the controller's
/// tunable ones (ControllerConfig includes them, marked config::Tunable): a member added here is
/// reloaded. Trivially copyable (it crosses into the loop by value).
struct ControllerTunables {
  ServoConfig servo{};
  GazeConfig gaze{};
  // Detection gates.
  double max_fit_rms_px{1.5};
  double max_border_fraction{0.3};  ///< the ball
  /// Markers: a marker cut by the image border has a biased centre, and the estimator would
  /// carry that bias on after the marker is gone.
  double max_marker_border_fraction{0.0};
  int min_marker_area_px{6};
  /// Re-target the reach when the ball, seen at the fixed pose, moved more than this [m].
  double retarget_m{0.02};
  /// Only a whole ball re-targets: its blob fills at least this fraction of the fitted ellipse
  /// (a hand in front of it leaves a bite out, and the fit of what is left moves its centre).
  double retarget_min_fill{0.9};
  /// ... and only when no hand marker (as estimated) is within this of its outline in either
  /// eye [px]: a hand next to the ball shares its blob or hides part of it.
  double retarget_hand_clearance_px{15.0};
};
static_assert(std::is_trivially_copyable_v<ControllerTunables>);

/// The controller's set-up, and its tunables (the base: `config.servo`, `config.retarget_m`).
struct ControllerConfig : ControllerTunables {
  kinematics::Side arm_side{kinematics::Side::kRight};
  /// The head pose the model was babbled with (board order [deg]); reaching happens there.
  std::array<double, 6> fixed_head_deg{-32.0, 0.0, -16.0, -25.0, 0.0, 11.0};
  /// The wrist yaw held while babbling and reaching [deg].
  double fixed_wrist_yaw_deg{5.0};
  /// Torso angles when there is no torso group (board order: yaw, roll, pitch [deg]).
  std::array<double, 3> torso_deg{0.0, 0.0, 0.0};
  /// The servo's box for the six modelled joints [deg] (e.g. the babbling box); empty = the
  /// joint limits. Always intersected with the limiter's box.
  std::vector<double> arm_box_min_deg{};
  std::vector<double> arm_box_max_deg{};
  SetpointLimiterConfig arm_limits{};
  SetpointLimiterConfig head_limits{};
  /// The arm's set-points and babbling's poses kept away from the table and the body.
  WorkspaceGuardConfig workspace_guard{};
  EstimatorConfig estimator{};
  BroydenConfig broyden{};
  BallTargetConfig ball_target{};
  JacobianSource jacobian{JacobianSource::kModel};
  ReachHead reach_head{ReachHead::kFixed};
  /// The markers' centres in the hand frame [m], FeatureModel order. When given, while
  /// reaching a marker the eyes cannot measure (the palm, turned to the table over the ball)
  /// is located from those both eyes see: triangulated, fitted as a rigid hand
  /// (control/gaze/hand_pose.h), and projected. Empty = off.
  std::vector<std::array<double, 3>> hand_markers_m{};
  double hand_fit_max_rms_m{0.003};  ///< a worse rigid fit locates nothing
  /// Pipeline object indices: the ball, and the five markers in FeatureModel order.
  int ball_object{0};
  std::array<int, 5> marker_objects{1, 2, 3, 4, 5};
  /// A posture is reached within this [deg], and settled when also slower than settle speed
  /// for settle_s.
  double posture_tolerance_deg{0.5};
  double settle_velocity_deg_s{2.0};
  double settle_s{0.15};
  /// While holding, tracking or reaching, an arm joint this far behind its set-point met
  /// something (the table, the ball held down, a person): the arm stops where it is measured,
  /// no longer pushing, and the request fails `contact` [deg]; 0 = off. Free motion at the
  /// limiter's speeds lags by ≈ 3° in the simulator. Babbling has its own
  /// (babbling.contact_error_deg), which backs off and goes on with the next pose.
  double contact_error_deg{10.0};
  /// A telemetry record every this many cycles (and on every frame).
  int telemetry_decimation{1};
};

/// A mode request: a value, so that it crosses into the loop through a lock-free ring.
struct ModeRequest {
  Mode mode{Mode::kIdle};
  std::uint64_t id{0};  ///< echoed by the status; 0 is "none"
  /// hold / babble: the arm posture (board order [rad]); otherwise hold where it is.
  bool has_arm_target{false};
  std::array<double, 7> arm_target{};
  /// hold: the head posture [rad] (babble/reach always use the fixed head pose).
  bool has_head_target{false};
  std::array<double, 6> head_target{};
  /// reach
  ReachKind reach{ReachKind::kBall};
  /// kBall: the ball's root-frame position; when false, the gaze's centred triangulation.
  bool has_ball{false};
  std::array<double, 3> p_RootBall{};
  /// kPose: the twenty target features [px] at the fixed head pose.
  std::array<double, kNumFeatures> pose_features{};
  /// babble with an attached Babbler: the first pose index of the sequence (e.g. a dataset's
  /// next_pose() to resume).
  std::int64_t babble_first_index{0};
};

/// What the loop reports. Plain, fixed size.
struct ControllerStatus {
  std::int64_t time_ns{0};
  std::uint64_t cycle{0};
  Mode mode{Mode::kIdle};
  Phase phase{Phase::kNone};
  Outcome outcome{Outcome::kNone};
  std::uint64_t request_id{0};  ///< last request applied
  std::uint64_t done_id{0};     ///< last request finished (phase kDone, kSettled or kFailed)
  hal::Status hal_status{hal::Status::kOk};
  hal::FaultMask faults{hal::kNoFault};
  ServoStatus servo{ServoStatus::kIdle};
  double servo_error_px{0.0};  ///< largest controlled point error [px]
  double servo_rms_px{0.0};
  double servo_elapsed_s{0.0};
  std::int64_t servo_steps{0};
  std::int64_t converged_steps{-1};
  double converged_s{-1.0};
  GazeStatus gaze{GazeStatus::kIdle};
  bool ball_known{false};
  std::array<double, 3> p_RootBall{};  ///< latest ball estimate (root frame)
  double ball_spread_m{0.0};
  /// The markers triangulated from the latest frame (root frame [m]): bit m of `markers_seen`
  /// is set when marker m was seen in both eyes and its two points agree (reprojection within
  /// kMaxMarkerReprojectionPx); the others' positions are NaN.
  std::uint32_t markers_seen{0};
  std::array<std::array<double, 3>, kNumMarkers> p_RootMarkers{};
  int ball_frames{0};
  std::array<double, 7> arm{};   ///< measured [rad]
  std::array<double, 6> head{};  ///< measured [rad]
  std::uint64_t frames{0};       ///< detections consumed
  std::int64_t points_accepted{0};
  std::int64_t points_rejected{0};
  std::int64_t markers_located{0};  ///< unseen marker points located from the rigid hand fit
  std::uint64_t telemetry_dropped{0};
  std::uint32_t limited_joints{0};  ///< servo: joints held at their limits
  std::uint32_t clamped_joints{0};  ///< safety: joints clamped this cycle (arm bits 0–6, head 8–13)
  std::int64_t broyden_updates{0};
  std::int64_t guard_stops{0};  ///< cycles the workspace guard held the arm
  Clearance guard_clearance{};  ///< why, the last time
  std::int64_t contacts{0};     ///< holds and reaches stopped by a contact
  int last_contact_joint{-1};   ///< the arm joint furthest behind, the last time
  double last_contact_error_deg{0.0};
};

/// One cycle, for the report and the recorder.
struct TelemetryRecord {
  std::int64_t time_ns{0};
  std::uint64_t cycle{0};
  Mode mode{Mode::kIdle};
  Phase phase{Phase::kNone};
  ServoStatus servo{ServoStatus::kIdle};
  GazeStatus gaze{GazeStatus::kIdle};
  bool new_frame{false};
  std::int64_t frame_capture_ns{0};
  std::array<double, 7> arm{};
  /// The arm's and head's position set-points, written to them this cycle when `commanding`.
  bool commanding{false};
  std::array<double, 7> arm_command{};
  std::array<double, 6> head{};
  std::array<double, 6> head_command{};
  std::array<double, kNumFeatures> estimate{};  ///< s̃ [px]
  std::array<double, kNumFeatures> target{};    ///< s* [px] (reach)
  std::array<double, kNumFeatures> weights{};
  std::array<double, kNumFeatures> measured{};  ///< the frame's (NaN when unseen / no frame)
  std::array<double, 4> ball_uv{};              ///< the frame's ball (NaN when unseen)
  bool ball_known{false};
  std::array<double, 3> p_RootBall{};  ///< the ball's estimate (NaN while unknown)
  /// The frame's markers triangulated (root frame [m]; NaN when unseen / no frame).
  std::array<std::array<double, 3>, kNumMarkers> p_RootMarkers{};
  double error_px{0.0};
  double rms_px{0.0};
  std::uint32_t limited_joints{0};
};

/// What one cycle gives the controller: the time, the period, the arm and head as read this
/// cycle, and the limiters its commands go through (their boxes, and their last set-points:
/// what the motors follow, from which the servo and the gaze go on). Plain; the pointers
/// must stay valid until the cycle's Publish.
struct ControllerInputs {
  std::int64_t now_ns{0};
  double dt_s{0.0};
  const hal::JointState* arm{nullptr};        ///< 7 joints
  const hal::JointState* head{nullptr};       ///< 6 joints
  hal::Status read_status{hal::Status::kOk};  ///< the worse of the two reads
  const SetpointLimiter* arm_limiter{nullptr};
  const SetpointLimiter* head_limiter{nullptr};
};

/// What the controller asks of one cycle: position set-points for the arm and the head in
/// direct mode (before the limiters), when commanding.
struct ControllerCommands {
  bool commanding{false};
  /// First cycle of commanding: switch to direct mode and start the limiters from the
  /// measured positions.
  bool start{false};
  std::array<double, 7> arm{};
  std::array<double, 6> head{};
};

/// How the cycle carried the commands out, for Publish.
struct ControllerWrite {
  std::array<double, 7> arm{};  ///< the set-points as limited (and written)
  std::array<double, 6> head{};
  std::uint32_t clamped_joints{0};       ///< arm bits 0–6, head 8–13
  hal::Status status{hal::Status::kOk};  ///< the worse of the groups' answers
  bool guarded{false};                   ///< the arm's set-points were held by the workspace guard
  Clearance guard_clearance{};
};

/// Hints for the vision thread: where the markers and the ball are expected in the next frame
/// (to restrict its search windows). Plain, fixed size.
struct VisionHints {
  std::int64_t time_ns{0};
  bool valid{false};
  std::array<double, kNumFeatures> markers{};  ///< predicted [px]
  bool ball_valid{false};
  std::array<double, 4> ball{};  ///< predicted ball points (u_L, v_L, u_R, v_R) [px]
};

/// The vision thread's search windows from the controller's hints: a window of half-size
/// `half_size_px` around each marker's predicted point in each eye (objects
/// `marker_objects`); the ball is searched whole. False (and `windows` untouched) when the
/// hints hold no prediction.
bool MarkerSearchWindows(const VisionHints& hints, const std::array<int, 5>& marker_objects,
                         double half_size_px, std::array<vision::EyeWindows, 2>* windows);

/// Not copyable. See the file comment for the threading rules.
class Controller {
 public:
  static constexpr std::size_t kTelemetryCapacity = 8192;
  static constexpr std::size_t kRequestCapacity = 16;

  /// Sizes the controller for the joint groups (`torso` may be null: config.torso_deg): reads
  /// their limits and the torso's angles, here only. Throws std::invalid_argument for groups
  /// of the wrong size or bad settings.
  Controller(const ControllerConfig& config, const kinematics::IcubKinematics& kinematics,
             const hal::CameraIntrinsics& intrinsics, hal::JointGroup* arm, hal::JointGroup* head,
             hal::JointGroup* torso = nullptr);
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  const ControllerConfig& config() const { return config_; }
  /// Throws std::invalid_argument for tunables Retune would refuse (gains, gates).
  static void Validate(const ControllerTunables& tunables);
  /// New tunables between two cycles, from the loop's own thread (a daemon reload): a
  /// running track or reach goes on with its target and its α ramp where it is. Real-time
  /// safe; call Validate first.
  void Retune(const ControllerTunables& tunables);

  // ----- non-real-time side -----
  /// Queues a request (applied at the next cycle). False when the queue is full.
  bool RequestMode(const ModeRequest& request);
  /// Swaps the feature model in (null: none). The controller may still use the old one during
  /// the cycle that is running; keep it alive until status().cycle has advanced by 2.
  void SetModel(FeatureModel* model);
  FeatureModel* model() const { return model_.load(std::memory_order_acquire); }
  /// The babbling engine that kBabble requests run (null: kBabble only goes to the request's
  /// posture with the head at the fixed pose), for `num_poses` poses per request. Not owned;
  /// call while no babble request runs. With a babbler, a babble request is done (kDone) when
  /// the babbler is.
  void AttachBabbler(Babbler* babbler, std::int64_t num_poses);
  /// Online adaptation: while reaching, every frame's accepted markers, with the joint angles
  /// at its capture time, are posted to `adapter` (null: none). Not owned; the adapter's
  /// Process() runs on a supervisor thread.
  void AttachAdapter(ForwardModelAdapter* adapter);
  /// Fetches the newest status into `status`; false when none is newer than the last fetched.
  bool PollStatus(ControllerStatus* status);
  /// The newest status fetched by PollStatus.
  const ControllerStatus& status() const { return status_out_.read_buffer(); }
  /// Pops one telemetry record; false when the ring is empty.
  bool PopTelemetry(TelemetryRecord* record) { return telemetry_->TryPop(record); }
  /// The vision thread publishes its detections here (write_buffer + Publish, or Write).
  rt::TripleBuffer<vision::StereoDetections>& detections() { return detections_; }
  /// The vision thread reads its hints here (Update + read_buffer).
  rt::TripleBuffer<VisionHints>& hints() { return hints_; }

  /// The cameras at the fixed head pose (for targets given as 3-D points).
  const StereoRig& fixed_rig() const { return fixed_rig_; }
  const kinematics::IcubKinematics& kinematics() const { return kinematics_; }
  /// The gaze as configured (its head box is the head limiter's).
  const GazeController& gaze() const { return gaze_; }
  const std::array<double, kinematics::kTorsoJoints>& torso_angles() const { return torso_angles_; }
  /// The arm's workspace guard (configured with the controller; the head's box follows the
  /// measured head every cycle). The cycle's arm output and the babbler check with it.
  const WorkspaceGuard& workspace_guard() const { return guard_; }
  /// The eyes the current (or last) reach works in (real-time thread).
  const StereoRig& reach_rig() const { return reach_rig_; }
  /// The fixed head pose [rad] and the servo box of the six modelled joints.
  const HeadVector& fixed_head() const { return fixed_head_; }
  const JointVector& arm_box_min() const { return box_lo_; }
  const JointVector& arm_box_max() const { return box_hi_; }

  // ----- real-time side -----
  /// One control cycle on `in`: fills `out` (and calls no joint group). Real-time safe.
  void Cycle(const ControllerInputs& in, ControllerCommands* out);
  /// After the limit and write phases of the same cycle: takes the set-points as limited
  /// (the servo's and the gaze's next start) and publishes the status, the hints and the
  /// telemetry. Real-time safe.
  void Publish(const ControllerWrite& write);

 private:
  struct Frame;
  void ApplyRequest(const ModeRequest& request, std::int64_t now_ns);
  void EnterCommanding();
  void FillCommands(ControllerCommands* out) const;
  /// A hold, track or reach whose arm fell behind its set-points by contact_error_deg stops
  /// where the arm is and fails kContact.
  void StopOnContact();
  /// Fails the running request with `outcome`, the arm held at `posture` (board order [rad]).
  void StopArmAt(const std::array<double, 7>& posture, Outcome outcome);
  void ProcessFrame(const vision::StereoDetections& d, std::int64_t now_ns);
  /// Fills in unmeasured markers of measurement_ from the rigid fit of the measured ones.
  void LocateUnseenMarkers();
  /// The frame's markers seen in both eyes, triangulated through `rig` (the head at capture).
  void TriangulateMarkers(const StereoRig& rig);
  /// At a request: the head posture and eyes the reach works in (reach_head_, reach_rig_), and
  /// the model told so.
  void ChooseReachView();
  void StepHoldOrBabble(double dt_s);
  void StepBabbler(std::int64_t now_ns, double dt_s);
  void PostToAdapter(const JointVector& q_c);
  void StepTrack(double now_s, double dt_s);
  void StepReach(std::int64_t now_ns, double dt_s);
  void StartServo(std::int64_t now_ns);
  /// The ball task's targets for a ball at `p_RootBall`, approached along
  /// ball_target.approach_world (final_target_, and target_: the approach's waypoint first when
  /// `from_standoff` and ball_target.standoff_m > 0). False when the pre-grasp point is behind an
  /// eye.
  bool AimAtBall(const Eigen::Vector3d& p_RootBall, bool from_standoff);
  void Finish(Phase phase, Outcome outcome);
  bool Settled(const std::array<double, 7>& arm_target, double dt_s);
  /// The head is at `head_target` (clamped into its limiter's box) and still.
  bool HeadAt(const std::array<double, 6>& head_target) const;

  ControllerConfig config_;
  kinematics::IcubKinematics kinematics_;
  hal::CameraIntrinsics intrinsics_;
  std::array<double, kinematics::kTorsoJoints> torso_angles_{};
  WorkspaceGuard guard_;
  std::int64_t guard_stops_{0};
  Clearance guard_clearance_{};
  std::int64_t contacts_{0};
  int last_contact_joint_{-1};
  double last_contact_error_deg_{0.0};
  StereoRig fixed_rig_;
  // The reach's head posture and its eyes: fixed_head_ and fixed_rig_ unless ReachHead::kCurrent
  // kept the head where it was.
  StereoRig reach_rig_;
  bool locate_unseen_{false};
  std::array<Eigen::Vector3d, kNumMarkers> p_HandMarker_{};
  std::int64_t markers_located_{0};
  HeadVector fixed_head_{HeadVector::Zero()};
  HeadVector reach_head_{HeadVector::Zero()};
  JointVector box_lo_{JointVector::Zero()}, box_hi_{JointVector::Zero()};
  double fixed_wrist_yaw_{0.0};

  // Exchanges.
  std::atomic<FeatureModel*> model_{nullptr};
  std::atomic<Babbler*> babbler_{nullptr};
  std::atomic<std::int64_t> babble_poses_{0};
  std::atomic<ForwardModelAdapter*> adapter_{nullptr};
  rt::SpscRing<ModeRequest, kRequestCapacity> requests_;
  rt::TripleBuffer<vision::StereoDetections> detections_;
  rt::TripleBuffer<VisionHints> hints_;
  rt::TripleBuffer<ControllerStatus> status_out_;
  // On the heap (~9 MB): a Controller fits on a thread's stack.
  std::unique_ptr<rt::SpscRing<TelemetryRecord, kTelemetryCapacity>> telemetry_{
      std::make_unique<rt::SpscRing<TelemetryRecord, kTelemetryCapacity>>()};

  // Parts. The limiters are the cycle's (this cycle's inputs).
  const SetpointLimiter* arm_limiter_{nullptr};
  const SetpointLimiter* head_limiter_{nullptr};
  ImageServo servo_;
  GazeController gaze_;
  FeatureEstimator estimator_;
  BroydenModel broyden_model_;
  BroydenCorrection broyden_correction_;
  JacobianProbe probe_;
  JointHistory<kinematics::kHeadJoints> head_history_;

  // Cycle state (all preallocated).
  const hal::JointState* arm_state_{nullptr};
  const hal::JointState* head_state_{nullptr};
  std::int64_t now_ns_{0};
  ModeRequest request_{};
  Mode mode_{Mode::kIdle};
  Phase phase_{Phase::kNone};
  Outcome outcome_{Outcome::kNone};
  std::uint64_t request_id_{0}, done_id_{0};
  std::uint64_t cycle_{0};
  std::uint64_t frames_{0};
  hal::Status hal_status_{hal::Status::kOk};
  bool commanding_{false};
  bool starting_{false};  // commanding from this cycle on: direct mode, limiters restarted
  std::array<double, 7> arm_q_{}, arm_cmd_{}, arm_desired_{};
  std::array<double, 6> head_q_{}, head_cmd_{}, head_desired_{};
  std::uint32_t clamped_{0};
  double settled_for_s_{0.0};
  JointVector q_model_{JointVector::Zero()};  // the six modelled joints, measured
  FeatureVector predicted_{FeatureVector::Zero()};
  FeatureJacobian jacobian_{FeatureJacobian::Zero()};
  FeatureVector estimate_{FeatureVector::Zero()};
  bool estimate_valid_{false};
  ServoTarget target_{};
  bool have_target_{false};
  // A ball reach's pre-grasp target while the palm is still on its way to the approach's
  // waypoint (target_ then), and whether it is.
  ServoTarget final_target_{};
  bool at_standoff_{false};
  Eigen::Vector3d p_RootBallTarget_{0, 0, 0};
  Eigen::Vector3d p_RootBallSeen_{0, 0, 0};
  int ball_seen_frames_{0};
  bool new_frame_{false};
  std::int64_t frame_capture_ns_{0};
  FeatureMeasurement measurement_{};
  std::array<double, 4> ball_uv_{};
  std::uint32_t markers_seen_{0};
  std::array<std::array<double, 3>, kNumMarkers> p_RootMarkers_{};
  Babbler* babbling_{nullptr};   // the babbler the running babble request drives
  bool babbler_started_{false};  // once the head is at the fixed pose
  std::array<double, 7> babble_target_{}, babble_speed_{};
  // The head's posture for the babbling pose (BabblingConfig::head_range_deg), once one is set.
  std::array<double, 6> babble_head_target_{};
  bool babble_head_moving_{false};
  Capture adapter_capture_{};
  TelemetryRecord record_{};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct EnumNames<control::JacobianSource> {
  static constexpr std::array<std::pair<control::JacobianSource, std::string_view>, 3> kNames{{
      {control::JacobianSource::kModel, "model"},
      {control::JacobianSource::kModelBroyden, "model+broyden"},
      {control::JacobianSource::kBroyden, "broyden"},
  }};
};
template <>
struct EnumNames<control::ReachHead> {
  static constexpr std::array<std::pair<control::ReachHead, std::string_view>, 2> kNames{{
      {control::ReachHead::kFixed, "fixed"},
      {control::ReachHead::kCurrent, "current"},
  }};
};
template <>
struct EnumNames<kinematics::Side> {
  static constexpr std::array<std::pair<kinematics::Side, std::string_view>, 2> kNames{{
      {kinematics::Side::kLeft, "left"},
      {kinematics::Side::kRight, "right"},
  }};
};
template <>
struct Schema<control::ControllerTunables> {
  static void Describe(Fields<control::ControllerTunables>* f);
};
template <>
struct Schema<control::ControllerConfig> {
  static void Describe(Fields<control::ControllerConfig>* f);
};
}  // namespace cubreach::config
