#pragma once

/// @file
/// D3.5's experiment on the simulator, as pieces the demo (`cubreach demo`), its tests and the
/// reach benchmark share:
///   - the vision objects and colour learning from rendered images with ground-truth masks;
///   - the oracle feature model of a scenario (for tests and the benchmark only);
///   - LockStepRig: the simulator, the vision pipeline and the controller in one lock-step loop
///     (vision results are delivered to the controller a configurable latency after their
///     capture, as a vision thread would deliver them);
///   - reach episodes: look at the ball (track), reach it, and measure the result against the
///     simulator's ground truth.
///
/// Everything here is non-real-time glue around real-time parts; it may allocate and throw.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/controller_cycle.h"
#include "control/oracle_model.h"
#include "control/servo/reach_prediction.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"
#include "vision/color_database.h"
#include "vision/pipeline.h"

namespace cubreach::demo {

/// Pipeline object 0 is the ball, objects 1 … 5 the markers (kinematics marker order).
inline constexpr int kBallObject = 0;
inline constexpr int kFirstMarkerObject = 1;

/// The colour names the demo learns: "ball" and the scenario's marker names.
std::vector<std::string> ObjectColourNames(const sim::Scenario& scenario);

/// The pipeline configuration for the ball and the five markers.
vision::PipelineConfig DemoPipelineConfig(const sim::Scenario& scenario);

/// A mask (CV_8UC1) of where `truth` says object `object` (kBallObject or a marker object)
/// is in eye `eye`: its exact outline (ProjectSphere) scaled by `shrink`, so that the edge
/// pixels (blended with the background) are left out; empty when the object's centre is
/// hidden, behind the eye or outside the image.
cv::Mat TruthMask(const sim::GroundTruth& truth, int eye, int object, double shrink);

struct ColourLearningResult {
  vision::ColorDatabase database;
  std::vector<int> pixels;  ///< per object: pixels learnt from
  int views{0};             ///< stereo pairs used
  cv::Mat sample;           ///< one eye image with the masks outlined (for the report)
};

/// Learns every object's colour from the frames the simulation renders at the given arm
/// postures (board order [rad], moved to in position mode): D3.5's colour database made from
/// "images of interest" — here rendered images with ground-truth masks. Lock-step only.
ColourLearningResult LearnColours(sim::SimRobot& robot,
                                  const std::vector<std::array<double, 7>>& arm_postures,
                                  double mask_shrink = 0.7);

/// The oracle feature model for the scenario's robot's `arm` at head pose `head_rad` with the
/// wrist yaw at `wrist_yaw_rad` (the left hand's markers: the right's mirrored).
control::OracleModelConfig OracleConfig(const sim::Scenario& scenario,
                                        const std::array<double, 6>& head_rad, double wrist_yaw_rad,
                                        kinematics::Side arm = kinematics::Side::kRight);

/// The joint group of an arm ("right_arm", "left_arm").
std::string_view ArmGroup(kinematics::Side arm);

/// Enables `side`'s arm in position mode at its measured posture: a disabled arm falls (only
/// its gearbox friction holds it, as on the robot's boards), onto the table for a hanging arm.
void HoldArm(sim::SimRobot& robot, kinematics::Side side);

/// The scenario's hand markers on `arm` in its hand frame [m] (the left hand's: the right's
/// mirrored, kinematics::MirroredHandPoint), in the scenario's order.
std::vector<std::array<double, 3>> HandMarkerPositions(const sim::Scenario& scenario,
                                                       kinematics::Side arm);

struct RigOptions {
  double control_period_s{0.002};  ///< controller cycle (the physics steps at the scenario's)
  double vision_latency_s{0.03};   ///< capture → detections delivered to the controller
  bool search_windows{true};       ///< restrict the search around the controller's hints
  double window_half_size_px{40.0};
};

/// Truth sampled at each frame, for the report.
struct FrameTruth {
  std::int64_t time_ns{0};
  std::array<std::array<double, 4>, control::kNumMarkers> markers{};  ///< true (u_L, v_L, u_R, v_R)
  std::array<double, 3> p_WorldBall{};
  std::array<double, 3> p_WorldPalm{};
};

/// The controller over the simulator with vision in the loop, in lock-step. Not copyable.
class LockStepRig {
 public:
  /// `robot` (lock-step, rendering) and `pipeline` must outlive the rig. Enables the arm
  /// (config.arm_side's) and head groups; makes the controller.
  LockStepRig(sim::SimRobot* robot, vision::Pipeline* pipeline,
              const control::ControllerConfig& config, const RigOptions& options = {});
  ~LockStepRig();
  LockStepRig(const LockStepRig&) = delete;
  LockStepRig& operator=(const LockStepRig&) = delete;

  control::Controller& controller() { return *controller_; }
  /// Attaches `adapter` to the controller (which posts its observations) and processes it after
  /// each camera frame: the supervisor thread's work on the robot, here in lock-step, so that
  /// the model adapts while a reach runs. nullptr detaches.
  void AttachAdapter(control::ForwardModelAdapter* adapter);
  sim::SimRobot& robot() { return *robot_; }
  sim::Simulation& simulation() { return robot_->simulation(); }
  const RigOptions& options() const { return options_; }

  /// One control period: deliver due detections, run the cycle, step the world, run vision
  /// on any new frame.
  void Step();
  /// Steps until `done(status)` holds or `timeout_s` of simulated time passed; `each` (optional)
  /// runs after every cycle. Returns whether `done` held.
  bool RunUntil(const std::function<bool(const control::ControllerStatus&)>& done, double timeout_s,
                const std::function<void()>& each = {});
  /// Sends a request with a fresh id and runs until it is done (done_id) or `timeout_s`. Several
  /// rigs may share one robot (one per workspace tile), one stepping at a time: a rig whose
  /// robot another rig has stepped since idles its controller first, so that the request starts
  /// from the measured joints.
  bool Request(control::ModeRequest request, double timeout_s,
               const std::function<void()>& each = {});

  double now_s() const { return static_cast<double>(robot_->now_ns()) * 1e-9; }
  const control::ControllerStatus& status() const { return status_; }
  /// The last frame that went through vision, and its detections.
  const hal::StereoFrame& last_frame() const { return frame_; }
  const vision::StereoDetections& last_detections() const { return last_detections_; }

  /// Records telemetry and per-frame truth while on (cleared by StartRecording).
  void StartRecording();
  void StopRecording() { recording_ = false; }
  const std::vector<control::TelemetryRecord>& telemetry() const { return telemetry_; }
  const std::vector<FrameTruth>& frame_truth() const { return truth_log_; }
  std::uint64_t frames_processed() const { return frames_processed_; }

 private:
  struct InFlight {
    std::int64_t deliver_ns{0};
    vision::StereoDetections detections{};
  };
  void Vision();

  sim::SimRobot* robot_;
  vision::Pipeline* pipeline_;
  RigOptions options_;
  kinematics::Side arm_side_;
  std::unique_ptr<control::Controller> controller_;
  std::unique_ptr<control::ControllerCycle> cycle_;  // the cycle around it
  control::ForwardModelAdapter* adapter_{nullptr};
  std::int64_t period_ns_;
  std::uint64_t next_id_{1};
  control::ControllerStatus status_{};
  hal::StereoFrame frame_;
  sim::GroundTruth truth_;
  vision::StereoDetections last_detections_{};
  std::vector<InFlight> in_flight_;
  bool recording_{false};
  std::vector<control::TelemetryRecord> telemetry_;
  std::vector<FrameTruth> truth_log_;
  std::uint64_t frames_processed_{0};
  std::int64_t last_step_end_ns_{-1};  // the robot's time after this rig's last step
};

/// A picture of one instant: world view and both eyes, with the detections drawn on the eyes
/// (the ball's fitted ellipse as in D3.5 Fig. 5, the markers' ellipses, the targets).
struct Pictures {
  cv::Mat world;
  cv::Mat left;
  cv::Mat right;
};
/// Takes the world view from the simulation and draws `detections` and `targets` (u_L, v_L,
/// u_R, v_R per marker; NaN = none) on copies of `frame`'s images.
Pictures TakePictures(sim::Simulation& simulation, const hal::StereoFrame& frame,
                      const vision::StereoDetections& detections,
                      const std::array<double, control::kNumFeatures>* targets);

struct ReachOptions {
  double track_timeout_s{8.0};
  double reach_timeout_s{25.0};
  double home_timeout_s{6.0};
  bool pictures{false};
  /// A reach counts as a success when the servo converged and, by ground truth, the palm
  /// marker is within this of its pre-grasp point [m].
  double success_distance_m{0.01};
  /// Where the arm goes, after the ball is triangulated, before the servo starts (board
  /// order, radians); none: the servo starts from home.
  std::optional<std::array<double, 7>> servo_start;
  /// A servo that stops out of reach or without progress is started again, from servo_start,
  /// up to this many attempts in all: the model has adapted to what the eyes saw during the
  /// attempt (D3.5's follow-up updated its model after each attempt).
  int attempts{1};
  /// Before the arm moves, the servo is rolled out on the model (control/servo/reach_prediction.h):
  /// a ball the model knows no posture for is refused with the reason, never chased.
  bool predict{true};
  control::ReachPredictionOptions prediction{};
};

/// What one reach did, measured against the simulator's ground truth.
struct ReachResult {
  int index{0};
  std::array<double, 3> p_WorldBall{};          ///< true, at the start
  std::array<double, 3> p_WorldBallEstimate{};  ///< triangulated while tracking
  double triangulation_error_m{-1.0};
  double triangulation_spread_m{0.0};
  bool tracked{false};
  double track_time_s{0.0};
  control::Outcome outcome{control::Outcome::kNone};
  control::ServoStatus servo{control::ServoStatus::kIdle};
  bool success{false};
  double image_error_px{0.0};          ///< servo's (estimated features), largest controlled point
  double true_image_error_px{0.0};     ///< truth: palm marker's projections vs targets, largest
  double hand_target_distance_m{0.0};  ///< truth: palm marker to its pre-grasp point
  double hand_ball_distance_m{0.0};    ///< truth: palm marker centre to ball centre
  double ball_displacement_m{0.0};     ///< truth: how far the ball moved during the reach
  /// The head at the reach's end (encoders, board order) [deg], and the largest difference of a
  /// head joint from the fixed head pose [deg] (controller.reach_head).
  std::array<double, 6> head_deg{};
  double head_from_fixed_deg{0.0};
  /// Servo cycles to convergence (all of them when it did not converge), over every attempt.
  std::int64_t steps{-1};
  double time_s{-1.0};  ///< simulated servo time to convergence (or of the whole servo), summed
  int attempts{0};      ///< servo attempts made
  /// The model's rollout before the reach (ReachOptions::predict, a model set).
  std::optional<control::ReachPrediction> prediction;
  /// Not empty: the reach was refused before the arm moved, and why.
  std::string refused;
  std::array<double, control::kNumFeatures> target{};
  std::vector<control::TelemetryRecord> telemetry;  ///< during the reach
  std::vector<FrameTruth> frame_truth;
  Pictures start, end;  ///< when ReachOptions::pictures
};

/// Brings the arm to `home` (board order [rad]) and the head to the controller's fixed pose,
/// waiting up to `timeout_s`. False when they did not get there in time.
bool GoHome(LockStepRig& rig, const std::array<double, 7>& home, double timeout_s);

/// Puts the ball behind the robot, on the floor, out of the arm's reach (while the arm babbles
/// or moves home). False when the scenario has no ball.
bool PutBallAside(sim::World& world);

/// Moves the ball to `p_World` with the arm out of its way: the ball is put aside, the arm
/// sent home, and the ball placed (a reach leaves the hand where the last ball was, and a
/// failed one anywhere). False when the ball cannot be placed there.
bool PlaceBall(LockStepRig& rig, const std::array<double, 7>& home, double timeout_s,
               const Eigen::Vector3d& p_World);

/// What tracking the ball gave.
struct BallTrack {
  bool tracked{false};  ///< the gaze centred it in time
  bool known{false};    ///< triangulated (tracked, or seen though not centred in time)
  double time_s{0.0};
  Eigen::Vector3d p_RootBall{Eigen::Vector3d::Zero()};
  double spread_m{0.0};  ///< of the averaged triangulations
};

/// Tracks the ball from where the head is, for up to `timeout_s` of simulated time.
BallTrack TrackBall(LockStepRig& rig, double timeout_s);

/// Looks at the ball (track), then reaches it. `home` (board order [rad]) is where the arm
/// waits during tracking. When `ball` is given, tracking is skipped and that root-frame
/// position is reached (the benchmark reuses one triangulation for several Jacobians).
ReachResult RunReach(LockStepRig& rig, const std::array<double, 7>& home,
                     const ReachOptions& options, int index,
                     const Eigen::Vector3d* p_RootBall = nullptr);

/// The centre of the babbling box at the babbling's wrist yaw (board order [rad]): where the
/// demo's servo starts, inside the region the model was trained on.
std::array<double, 7> BabblingBoxCentre(const control::BabblingConfig& babbling);

/// How SampleReachableBalls decides that a ball is reachable.
struct ReachableOptions {
  /// Where the oracle servo starts (board order [rad]; the 7th value unused); none: the
  /// centre of the servo's box.
  std::optional<std::array<double, 7>> servo_start;
  /// A joint of the oracle's solution closer than this to the zone where the servo stops
  /// driving it (its `limit_margin_deg` from the box's edge) is pinned [deg]. The palm's point
  /// has three degrees of freedom: with more than three joints pinned the solution sits on the
  /// box's edge, reachable by the exact kinematics with exact features, while vision's noise
  /// leaves the servo a fraction of a pixel above its tolerance. Such balls are not reachable.
  double pinned_deg{1.0};
};

/// Whether a ball on the table is reachable with a controller config's box and fixed head: in
/// view of both eyes at the fixed head pose, and its pre-grasp point reached by the oracle servo
/// inside the servo's box with at least three joints free, clear of the ball and the table (a
/// kinematic check, no physics). Not copyable; not real-time.
class BallReachability {
 public:
  BallReachability(const sim::Scenario& scenario, const control::ControllerConfig& config,
                   const ReachableOptions& reachable = {});
  ~BallReachability();
  BallReachability(const BallReachability&) = delete;
  BallReachability& operator=(const BallReachability&) = delete;

  /// The ball's centre `p_World`; `posture` (optional): the oracle servo's final arm posture.
  bool Reachable(const Eigen::Vector3d& p_World, control::JointVector* posture = nullptr) const;

 private:
  control::ControllerConfig config_;
  kinematics::IcubKinematics kinematics_;
  std::unique_ptr<control::OracleModel> oracle_;
  control::JointVector lo_, hi_, start_;
  double pinned_rad_{0.0};
  double ball_radius_m_{0.0};
  double table_z_{0.0};
};

/// The centroid of the scenario's hand markers on `arm` in its hand frame [m]: where the head
/// looks for the hand.
Eigen::Vector3d HandMarkerCentroid(const sim::Scenario& scenario,
                                   kinematics::Side arm = kinematics::Side::kRight);

/// The head posture (board order [deg]) that looks at config.arm_side's hand at arm posture `arm`
/// (board order [rad]): the scenario markers' centroid centred in both eyes by the gaze's own law
/// (control::KinematicHandGaze), within the head's joint limits less config.head_limits' margin,
/// found from `from_deg`. Where a workspace tile's babbling and reaches look.
std::array<double, 6> HeadLookingAtHand(const sim::Scenario& scenario,
                                        const control::ControllerConfig& config,
                                        const std::array<double, 7>& arm,
                                        const std::array<double, 6>& from_deg);

/// Where random balls are drawn on the table top (world frame) [m]. The default is the part of
/// the table in front of the right hand.
struct TableArea {
  double x_min{0.12}, x_max{0.42};
  double y_min{-0.34}, y_max{0.06};
};

/// Random ball positions on the table that BallReachability finds reachable with `config`.
/// Deterministic for a seed.
std::vector<Eigen::Vector3d> SampleReachableBalls(const sim::Scenario& scenario,
                                                  const control::ControllerConfig& config,
                                                  int count, std::uint64_t seed,
                                                  const ReachableOptions& reachable = {});
/// Random ball positions in `area` reachable with any of the configs (e.g. one per workspace
/// tile), each with its own options. Deterministic for a seed.
std::vector<Eigen::Vector3d> SampleReachableBalls(
    const sim::Scenario& scenario,
    const std::vector<std::pair<control::ControllerConfig, ReachableOptions>>& configs, int count,
    std::uint64_t seed, const TableArea& area);

}  // namespace cubreach::demo
