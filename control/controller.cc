#include "control/controller.h"

#include "control/babbling/babbler.h"
#include "control/forward_model.h"
#include "control/gaze/hand_pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::control {

namespace kin = cubreach::kinematics;

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

hal::Status Worse(hal::Status a, hal::Status b) {
  return a != hal::Status::kOk ? a : b;
}

HeadVector ToHead(const std::array<double, 6>& a) {
  HeadVector v;
  for (int i = 0; i < 6; ++i) v(i) = a[static_cast<std::size_t>(i)];
  return v;
}
void FromHead(const HeadVector& v, std::array<double, 6>* a) {
  for (int i = 0; i < 6; ++i) (*a)[static_cast<std::size_t>(i)] = v(i);
}
}  // namespace

const char* ToString(Mode mode) {
  switch (mode) {
    case Mode::kIdle:
      return "idle";
    case Mode::kHold:
      return "hold";
    case Mode::kBabble:
      return "babble";
    case Mode::kTrack:
      return "track";
    case Mode::kReach:
      return "reach";
  }
  return "?";
}

const char* ToString(JacobianSource source) {
  switch (source) {
    case JacobianSource::kModel:
      return "model";
    case JacobianSource::kModelBroyden:
      return "model+broyden";
    case JacobianSource::kBroyden:
      return "broyden";
  }
  return "?";
}

const char* ToString(Phase phase) {
  switch (phase) {
    case Phase::kNone:
      return "none";
    case Phase::kMoving:
      return "moving";
    case Phase::kSettled:
      return "settled";
    case Phase::kHeadToFixed:
      return "head-to-fixed";
    case Phase::kProbing:
      return "probing";
    case Phase::kServoing:
      return "servoing";
    case Phase::kDone:
      return "done";
    case Phase::kFailed:
      return "failed";
  }
  return "?";
}

const char* ToString(Outcome outcome) {
  switch (outcome) {
    case Outcome::kNone:
      return "none";
    case Outcome::kSucceeded:
      return "succeeded";
    case Outcome::kNoModel:
      return "no-model";
    case Outcome::kNoBall:
      return "no-ball";
    case Outcome::kBadTarget:
      return "bad-target";
    case Outcome::kServoFailed:
      return "servo-failed";
    case Outcome::kGuarded:
      return "guarded";
    case Outcome::kContact:
      return "contact";
    case Outcome::kHalError:
      return "hal-error";
  }
  return "?";
}

Controller::Controller(const ControllerConfig& config, const kin::IcubKinematics& kinematics,
                       const hal::CameraIntrinsics& intrinsics, hal::JointGroup* arm,
                       hal::JointGroup* head, hal::JointGroup* torso)
    : config_(config),
      kinematics_(kinematics),
      intrinsics_(intrinsics),
      estimator_(config.estimator),
      broyden_model_(config.broyden),
      broyden_correction_(config.broyden),
      probe_(config.broyden) {
  if (arm == nullptr || arm->num_joints() != static_cast<std::size_t>(kin::kArmJoints)) {
    throw std::invalid_argument("controller: needs an arm group of 7 joints");
  }
  if (head == nullptr || head->num_joints() != static_cast<std::size_t>(kin::kHeadJoints)) {
    throw std::invalid_argument("controller: needs a head group of 6 joints");
  }
  if (torso != nullptr && torso->num_joints() != static_cast<std::size_t>(kin::kTorsoJoints)) {
    throw std::invalid_argument("controller: the torso group must have 3 joints");
  }
  auto check_object = [](int i, const char* what) {
    if (i < 0 || i >= vision::kMaxObjects) {
      throw std::invalid_argument(
          fmt::format("controller: {} object index {} out of range", what, i));
    }
  };
  check_object(config.ball_object, "ball");
  for (int i : config.marker_objects) check_object(i, "marker");
  if (config.telemetry_decimation < 1) {
    throw std::invalid_argument("controller: telemetry_decimation must be >= 1");
  }

  // The boxes of the limiters the commands will go through (the servo's and the gaze's).
  SetpointLimiter arm_limiter, head_limiter;
  arm_limiter.Configure(arm->limits(), config.arm_limits);
  head_limiter.Configure(head->limits(), config.head_limits);

  for (int i = 0; i < 3; ++i) {
    torso_angles_[static_cast<std::size_t>(i)] =
        config.torso_deg[static_cast<std::size_t>(i)] * kDegToRad;
  }
  if (torso != nullptr) {
    hal::JointState torso_state;
    torso_state.Resize(kin::kTorsoJoints);
    torso->Read(&torso_state);
    std::copy_n(torso_state.position.begin(), 3, torso_angles_.begin());
  }
  for (int i = 0; i < 6; ++i)
    fixed_head_(i) = config.fixed_head_deg[static_cast<std::size_t>(i)] * kDegToRad;
  fixed_wrist_yaw_ = config.fixed_wrist_yaw_deg * kDegToRad;
  std::array<double, 6> fixed_head{};
  FromHead(fixed_head_, &fixed_head);
  fixed_rig_ = StereoRig::FromHead(kinematics_, torso_angles_, fixed_head, intrinsics_);
  guard_.Configure(kinematics_, config.arm_side, torso_angles_, fixed_head, config.workspace_guard);
  reach_head_ = fixed_head_;
  reach_rig_ = fixed_rig_;
  if (!config.hand_markers_m.empty()) {
    if (config.hand_markers_m.size() != static_cast<std::size_t>(kNumMarkers)) {
      throw std::invalid_argument(
          fmt::format("controller: hand_markers_m needs {} positions, has {}", kNumMarkers,
                      config.hand_markers_m.size()));
    }
    for (std::size_t m = 0; m < p_HandMarker_.size(); ++m) {
      const auto& p = config.hand_markers_m[m];
      p_HandMarker_[m] = Eigen::Vector3d(p[0], p[1], p[2]);
    }
    locate_unseen_ = true;
  }

  const bool have_min = !config.arm_box_min_deg.empty();
  const bool have_max = !config.arm_box_max_deg.empty();
  if ((have_min && config.arm_box_min_deg.size() != kNumModelJoints) ||
      (have_max && config.arm_box_max_deg.size() != kNumModelJoints)) {
    throw std::invalid_argument("controller: arm_box_min_deg/arm_box_max_deg need 6 values");
  }
  for (int j = 0; j < kNumModelJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    box_lo_(j) = arm_limiter.min_position(j);
    box_hi_(j) = arm_limiter.max_position(j);
    if (have_min) box_lo_(j) = std::max(box_lo_(j), config.arm_box_min_deg[k] * kDegToRad);
    if (have_max) box_hi_(j) = std::min(box_hi_(j), config.arm_box_max_deg[k] * kDegToRad);
    if (!(box_hi_(j) > box_lo_(j))) {
      throw std::invalid_argument(fmt::format("controller: the servo box of joint {} is empty", j));
    }
  }
  servo_.Configure(config.servo, box_lo_, box_hi_);
  HeadVector head_lo, head_hi;
  for (int j = 0; j < 6; ++j) {
    head_lo(j) = head_limiter.min_position(j);
    head_hi(j) = head_limiter.max_position(j);
  }
  gaze_.Configure(kinematics_, torso_angles_, intrinsics_, head_lo, head_hi, config.gaze);
}

Controller::~Controller() = default;

void Controller::Validate(const ControllerTunables& tunables) {
  ImageServo::Validate(tunables.servo);
  GazeController::Validate(tunables.gaze);
  if (!(tunables.max_fit_rms_px > 0.0) || !(tunables.max_border_fraction >= 0.0) ||
      !(tunables.max_marker_border_fraction >= 0.0) || tunables.min_marker_area_px < 1 ||
      !(tunables.retarget_m > 0.0) || !(tunables.retarget_min_fill >= 0.0) ||
      !(tunables.retarget_hand_clearance_px >= 0.0)) {
    throw std::invalid_argument("controller: detection gates and re-targeting must be positive");
  }
}

void Controller::Retune(const ControllerTunables& tunables) {
  static_cast<ControllerTunables&>(config_) = tunables;
  servo_.Retune(tunables.servo);
  gaze_.Retune(tunables.gaze);
}

bool Controller::RequestMode(const ModeRequest& request) {
  return requests_.TryPush(request);
}

void Controller::SetModel(FeatureModel* model) {
  model_.store(model, std::memory_order_release);
}

void Controller::AttachBabbler(Babbler* babbler, std::int64_t num_poses) {
  babble_poses_.store(num_poses, std::memory_order_relaxed);
  babbler_.store(babbler, std::memory_order_release);
}

void Controller::AttachAdapter(ForwardModelAdapter* adapter) {
  adapter_.store(adapter, std::memory_order_release);
}

bool Controller::PollStatus(ControllerStatus* status) {
  const bool fresh = status_out_.Update();
  *status = status_out_.read_buffer();
  return fresh;
}

void Controller::Cycle(const ControllerInputs& in, ControllerCommands* out) {
  ++cycle_;
  const std::int64_t now_ns = in.now_ns;
  const double dt_s = in.dt_s;
  const double now_s = static_cast<double>(now_ns) * 1e-9;
  now_ns_ = now_ns;

  // --- the cycle's inputs
  arm_state_ = in.arm;
  head_state_ = in.head;
  arm_limiter_ = in.arm_limiter;
  head_limiter_ = in.head_limiter;
  hal_status_ = in.read_status;
  starting_ = false;
  std::copy_n(arm_state_->position.begin(), 7, arm_q_.begin());
  std::copy_n(head_state_->position.begin(), 6, head_q_.begin());
  guard_.SetHead(head_q_);
  for (int j = 0; j < kNumModelJoints; ++j) q_model_(j) = arm_q_[static_cast<std::size_t>(j)];
  const std::int64_t arm_stamp = arm_state_->stamp_ns != 0 ? arm_state_->stamp_ns : now_ns;
  const std::int64_t head_stamp = head_state_->stamp_ns != 0 ? head_state_->stamp_ns : now_ns;
  estimator_.RecordJoints(arm_stamp, q_model_);
  head_history_.Record(head_stamp, ToHead(head_q_));

  // --- requests
  ModeRequest request;
  while (requests_.TryPop(&request)) ApplyRequest(request, now_ns);

  // --- predict
  FeatureModel* model = model_.load(std::memory_order_acquire);
  const bool broyden_only = config_.jacobian == JacobianSource::kBroyden;
  FeatureModel* active =
      broyden_only ? (broyden_model_.initialised() ? &broyden_model_ : nullptr) : model;
  if (active != nullptr) {
    active->Predict(q_model_, &predicted_, &jacobian_);
  } else {
    predicted_.setConstant(kNaN);
    jacobian_.setZero();
  }

  // --- latest detections
  new_frame_ = false;
  if (detections_.Update()) ProcessFrame(detections_.read_buffer(), now_ns);

  // --- estimate
  if (active == &broyden_model_) {
    estimate_ = predicted_;  // re-anchored on every frame: no bias to add
  } else {
    estimator_.Estimate(predicted_, q_model_, &estimate_);
  }

  StopOnContact();

  // --- by mode
  switch (mode_) {
    case Mode::kIdle:
      break;
    case Mode::kHold:
      StepHoldOrBabble(dt_s);
      break;
    case Mode::kBabble:
      if (babbling_ != nullptr) {
        StepBabbler(now_ns, dt_s);
      } else {
        StepHoldOrBabble(dt_s);
      }
      break;
    case Mode::kTrack:
      StepTrack(now_s, dt_s);
      break;
    case Mode::kReach:
      StepReach(now_ns, dt_s);
      break;
  }

  // --- the commands (the cycle limits and writes them)
  FillCommands(out);
}

void Controller::StopOnContact() {
  if (config_.contact_error_deg <= 0.0 || !commanding_ || starting_ || mode_ == Mode::kIdle ||
      mode_ == Mode::kBabble || phase_ == Phase::kFailed) {
    return;
  }
  // arm_cmd_ is what the motors were last sent (after the limiter), arm_q_ where they are.
  int worst_joint = -1;
  double worst = 0.0;
  for (std::size_t j = 0; j < arm_q_.size(); ++j) {
    const double lag = std::abs(arm_cmd_[j] - arm_q_[j]);
    if (lag > worst) {
      worst = lag;
      worst_joint = static_cast<int>(j);
    }
  }
  if (worst <= config_.contact_error_deg * kDegToRad) return;
  ++contacts_;
  last_contact_joint_ = worst_joint;
  last_contact_error_deg_ = worst / kDegToRad;
  StopArmAt(arm_q_, Outcome::kContact);  // where it is: no longer pushing
}

void Controller::StopArmAt(const std::array<double, 7>& posture, Outcome outcome) {
  servo_.Stop();
  arm_desired_ = posture;
  request_.arm_target = posture;  // a hold holds there too
  Finish(Phase::kFailed, outcome);
}

void Controller::FillCommands(ControllerCommands* out) const {
  out->commanding = commanding_;
  out->start = starting_;
  out->arm = arm_desired_;
  out->head = head_desired_;
}

void Controller::EnterCommanding() {
  // Start from where the joints are, in direct mode (set-points every cycle, no trajectory
  // generator between us and the motors): the cycle switches the mode and restarts the
  // limiters from the measured positions; a refusal fails the request in Publish.
  arm_cmd_ = arm_q_;
  head_cmd_ = head_q_;
  commanding_ = true;
  starting_ = true;
}

void Controller::Finish(Phase phase, Outcome outcome) {
  phase_ = phase;
  outcome_ = outcome;
  done_id_ = request_id_;
}

void Controller::ApplyRequest(const ModeRequest& r, std::int64_t now_ns) {
  const double now_s = static_cast<double>(now_ns) * 1e-9;
  request_ = r;
  request_id_ = r.id;
  outcome_ = Outcome::kNone;
  servo_.Stop();
  gaze_.Stop();
  if (babbling_ != nullptr) babbling_->Stop();
  babbling_ = nullptr;
  settled_for_s_ = 0.0;
  if (r.mode == Mode::kIdle) {
    mode_ = Mode::kIdle;
    phase_ = Phase::kNone;
    commanding_ = false;
    done_id_ = r.id;
    return;
  }
  if (!commanding_) EnterCommanding();
  mode_ = r.mode;
  // Where to hold unless told: the last command (continuous with what the motors follow).
  if (!request_.has_arm_target) request_.arm_target = arm_cmd_;
  if (!request_.has_head_target) request_.head_target = head_cmd_;
  if (mode_ == Mode::kBabble) {
    request_.arm_target[6] = fixed_wrist_yaw_;
    FromHead(fixed_head_, &request_.head_target);
  }
  arm_desired_ = request_.arm_target;
  head_desired_ = request_.head_target;
  if (mode_ == Mode::kBabble) {
    babbling_ = babbler_.load(std::memory_order_acquire);
    if (babbling_ != nullptr) {
      // The babbler picks the postures; until its first one, stay where the command is.
      babble_target_ = arm_cmd_;
      babble_target_[6] = fixed_wrist_yaw_;
      babble_speed_.fill(0.0);
      babble_head_moving_ = false;
      arm_desired_ = arm_cmd_;
      babbler_started_ = false;  // started once the head is at the fixed pose (StepBabbler)
    }
  }
  if (mode_ != Mode::kReach) ChooseReachView();
  switch (mode_) {
    case Mode::kHold:
    case Mode::kBabble:
      phase_ = Phase::kMoving;
      break;
    case Mode::kTrack:
      phase_ = Phase::kMoving;
      gaze_.Start(now_s);
      break;
    case Mode::kReach:
      phase_ = Phase::kHeadToFixed;
      ChooseReachView();
      have_target_ = false;
      at_standoff_ = false;
      ball_seen_frames_ = 0;
      request_.arm_target[6] = fixed_wrist_yaw_;
      arm_desired_ = request_.arm_target;
      break;
    case Mode::kIdle:
      break;
  }
}

bool Controller::HeadAt(const std::array<double, 6>& head_target) const {
  const double tol = config_.posture_tolerance_deg * kDegToRad;
  const double vtol = config_.settle_velocity_deg_s * kDegToRad;
  for (std::size_t j = 0; j < 6; ++j) {
    // Targets outside the limiter's box are clamped: measure against what can be reached.
    const double target =
        std::clamp(head_target[j], head_limiter_->min_position(static_cast<int>(j)),
                   head_limiter_->max_position(static_cast<int>(j)));
    if (std::abs(head_q_[j] - target) >= tol || std::abs(head_state_->velocity[j]) >= vtol)
      return false;
  }
  return true;
}

bool Controller::Settled(const std::array<double, 7>& arm_target, double dt_s) {
  const double tol = config_.posture_tolerance_deg * kDegToRad;
  const double vtol = config_.settle_velocity_deg_s * kDegToRad;
  bool there = true;
  for (std::size_t j = 0; j < 7; ++j) {
    // Targets outside the limiter's box are clamped: measure against what can be reached.
    const double target = std::clamp(arm_target[j], arm_limiter_->min_position(static_cast<int>(j)),
                                     arm_limiter_->max_position(static_cast<int>(j)));
    there = there && std::abs(arm_q_[j] - target) < tol && std::abs(arm_state_->velocity[j]) < vtol;
  }
  there = there && HeadAt(head_desired_);
  settled_for_s_ = there ? settled_for_s_ + dt_s : 0.0;
  return settled_for_s_ + 1e-12 >= config_.settle_s;
}

void Controller::StepHoldOrBabble(double dt_s) {
  arm_desired_ = request_.arm_target;
  head_desired_ = request_.head_target;
  const bool settled = Settled(arm_desired_, dt_s);
  if (settled && phase_ == Phase::kMoving) {
    Finish(Phase::kSettled, Outcome::kSucceeded);
  } else if (!settled && phase_ == Phase::kSettled) {
    phase_ = Phase::kMoving;  // pushed away: no longer settled (done_id stays)
  }
}

void Controller::StepBabbler(std::int64_t now_ns, double dt_s) {
  if (!babble_head_moving_) head_desired_ = request_.head_target;
  if (!babbler_started_) {
    // The babbler holds the head where it finds it: bring it to the fixed pose first.
    phase_ = Phase::kMoving;
    if (!HeadAt(head_desired_)) return;
    babbling_->Start(request_.babble_first_index, babble_poses_.load(std::memory_order_relaxed));
    babbler_started_ = true;
  }
  BabblerInput input;
  input.now_ns = now_ns;
  input.arm_position = std::span<const double>(arm_state_->position.data(), 7);
  input.arm_velocity = std::span<const double>(arm_state_->velocity.data(), 7);
  input.head_position = std::span<const double>(head_state_->position.data(), 6);
  input.detections = frames_ > 0 ? &detections_.read_buffer() : nullptr;
  // What the limiter let through last cycle: the babbler's contact check measures against it.
  std::array<double, 7> setpoint{};
  if (arm_limiter_ != nullptr && arm_limiter_->has_last() && arm_limiter_->num_joints() >= 7) {
    for (int j = 0; j < 7; ++j) setpoint[static_cast<std::size_t>(j)] = arm_limiter_->last(j);
    input.arm_setpoint = setpoint;
  }
  ArmCommand command;
  const BabblerPhase phase = babbling_->Cycle(input, &command);
  if (command.new_target) {
    babble_target_ = command.position;
    babble_speed_ = command.reference_speed;
  }
  if (command.new_head_target) {
    babble_head_target_ = command.head_position;
    babble_head_moving_ = true;
  }
  if (babble_head_moving_) {
    // A ramp at the babbling's head speed (the head limiter still bounds it).
    const double step = babbling_->config().head_speed_deg_s * kDegToRad * dt_s;
    for (std::size_t j = 0; j < 6; ++j) {
      head_desired_[j] += std::clamp(babble_head_target_[j] - head_desired_[j], -step, step);
    }
  }
  // The babbler plans position-mode moves at reference speeds (all joints arriving together);
  // in direct mode the same move is a ramp of set-points at those speeds (the limiter still
  // bounds them).
  for (std::size_t j = 0; j < 7; ++j) {
    const double step = babble_speed_[j] * dt_s;
    const double error = babble_target_[j] - arm_desired_[j];
    arm_desired_[j] =
        step > 0.0 ? arm_desired_[j] + std::clamp(error, -step, step) : babble_target_[j];
  }
  if (phase == BabblerPhase::kDone) {
    if (phase_ != Phase::kDone) Finish(Phase::kDone, Outcome::kSucceeded);
  } else {
    phase_ = Phase::kMoving;
  }
}

void Controller::PostToAdapter(const JointVector& q_c) {
  ForwardModelAdapter* adapter = adapter_.load(std::memory_order_acquire);
  if (adapter == nullptr) return;
  Capture& c = adapter_capture_;
  c.pose = -1;  // not a babbling pose
  c.capture_ns = measurement_.capture_ns;
  for (int j = 0; j < kNumModelJoints; ++j) c.q[static_cast<std::size_t>(j)] = q_c(j);
  c.head = head_q_;
  c.num_markers = kNumMarkers;
  int seen = 0;
  for (int m = 0; m < kNumMarkers; ++m) {
    MarkerCapture& mc = c.markers[static_cast<std::size_t>(m)];
    for (int e = 0; e < 2; ++e) {
      const int i = FeatureIndex(m, 2 * e);
      const auto ei = static_cast<std::size_t>(e);
      mc.seen[ei] = measurement_.valid[static_cast<std::size_t>(i)];
      mc.u_px[ei] = mc.seen[ei] ? measurement_.features(i) : 0.0;
      mc.v_px[ei] = mc.seen[ei] ? measurement_.features(i + 1) : 0.0;
      seen += mc.seen[ei] ? 1 : 0;
    }
  }
  if (seen > 0) (void)adapter->Post(c);  // a full queue is counted by the adapter
}

void Controller::StepTrack(double now_s, double dt_s) {
  arm_desired_ = request_.arm_target;
  HeadVector next;
  const GazeStatus g = gaze_.Step(now_s, dt_s, ToHead(head_q_), ToHead(head_cmd_), &next);
  FromHead(next, &head_desired_);
  if (g == GazeStatus::kCentred && phase_ == Phase::kMoving)
    Finish(Phase::kDone, Outcome::kSucceeded);
  if (g != GazeStatus::kCentred && phase_ == Phase::kDone) phase_ = Phase::kMoving;
}

void Controller::StartServo(std::int64_t now_ns) {
  const double now_s = static_cast<double>(now_ns) * 1e-9;
  if (reach_head_ != fixed_head_ && !predicted_.allFinite()) {
    // At the servo's start posture the model carried into the current eyes gives a feature it
    // cannot (a point that does not triangulate): the head goes back to the fixed pose first
    // (kHeadToFixed goes on), where the networks predict directly.
    reach_head_ = fixed_head_;
    reach_rig_ = fixed_rig_;
    if (FeatureModel* model = model_.load(std::memory_order_acquire)) {
      std::array<double, 6> fixed_head{};
      FromHead(fixed_head_, &fixed_head);
      model->SetHead(fixed_head);
    }
    return;
  }
  if (request_.reach == ReachKind::kBall) {
    Eigen::Vector3d p_ball;
    if (request_.has_ball) {
      p_ball =
          Eigen::Vector3d(request_.p_RootBall[0], request_.p_RootBall[1], request_.p_RootBall[2]);
    } else {
      // What the gaze saw when it was last centred on the ball, head still; not the frames on
      // the head's way to the reach's view since (see GazeController::fixation_estimate).
      double spread = 0.0;
      int frames = 0;
      if (!gaze_.fixation_estimate(&p_ball, &spread, &frames) &&
          !gaze_.centred_estimate(&p_ball, &spread, &frames)) {
        if (!gaze_.ball_known()) {
          Finish(Phase::kFailed, Outcome::kNoBall);
          return;
        }
        p_ball = gaze_.p_RootBall();
      }
    }
    if (!AimAtBall(p_ball, /*from_standoff=*/true)) {
      Finish(Phase::kFailed, Outcome::kBadTarget);
      return;
    }
    p_RootBallTarget_ = p_ball;
    p_RootBallSeen_ = p_ball;
  } else {
    target_ = ServoTarget::Pose(Eigen::Map<const FeatureVector>(request_.pose_features.data()));
    if (!target_.features.allFinite()) {
      Finish(Phase::kFailed, Outcome::kBadTarget);
      return;
    }
  }
  have_target_ = true;
  if (config_.jacobian == JacobianSource::kBroyden) {
    JointVector q0;
    for (int j = 0; j < kNumModelJoints; ++j) q0(j) = arm_cmd_[static_cast<std::size_t>(j)];
    probe_.Start(q0, box_lo_, box_hi_, now_s);
    phase_ = Phase::kProbing;
    return;
  }
  if (model_.load(std::memory_order_acquire) == nullptr) {
    Finish(Phase::kFailed, Outcome::kNoModel);
    return;
  }
  broyden_correction_.Reset();
  servo_.Start(target_);
  phase_ = Phase::kServoing;
}

bool Controller::AimAtBall(const Eigen::Vector3d& p_RootBall, bool from_standoff) {
  const auto& a = config_.ball_target.approach_world;
  const Eigen::Vector3d approach_Root =
      kinematics_.X_RootWorld().linear() * Eigen::Vector3d(a[0], a[1], a[2]);
  const BallTarget final_target =
      MakeBallTarget(reach_rig_, p_RootBall, approach_Root, config_.ball_target);
  if (!final_target.valid) return false;
  final_target_ = final_target.servo;
  target_ = final_target.servo;
  at_standoff_ = false;
  if (from_standoff && config_.ball_target.standoff_m > 0.0) {
    const BallTarget standoff =
        MakeStandoffTarget(reach_rig_, p_RootBall, approach_Root, config_.ball_target);
    if (standoff.valid) {
      target_ = standoff.servo;
      at_standoff_ = true;
    }
  }
  return true;
}

void Controller::StepReach(std::int64_t now_ns, double dt_s) {
  switch (phase_) {
    case Phase::kHeadToFixed: {
      arm_desired_ = request_.arm_target;
      FromHead(reach_head_, &head_desired_);
      const double tol = config_.posture_tolerance_deg * kDegToRad;
      bool there = true;
      for (int j = 0; j < 6; ++j) {
        const double target = std::clamp(reach_head_(j), head_limiter_->min_position(j),
                                         head_limiter_->max_position(j));
        there = there && std::abs(head_q_[static_cast<std::size_t>(j)] - target) < tol;
      }
      // The servo starts where the arm was sent (request.arm_target) once it is there, or once
      // it is commanded there and has stopped short (held by something).
      const double vtol = config_.settle_velocity_deg_s * kDegToRad;
      bool arm_there = true, arm_stopped = true;
      for (int j = 0; j < kNumModelJoints; ++j) {
        const auto k = static_cast<std::size_t>(j);
        const double target = std::clamp(request_.arm_target[k], arm_limiter_->min_position(j),
                                         arm_limiter_->max_position(j));
        arm_there = arm_there && std::abs(arm_q_[k] - target) < tol;
        arm_stopped = arm_stopped && std::abs(arm_cmd_[k] - target) < 1e-9 &&
                      std::abs(arm_state_->velocity[k]) < vtol;
      }
      there = there && (arm_there || arm_stopped);
      if (there) StartServo(now_ns);
      break;
    }
    case Phase::kProbing:
      for (int j = 0; j < kNumModelJoints; ++j)
        arm_desired_[static_cast<std::size_t>(j)] = probe_.command()(j);
      if (probe_.done()) {
        broyden_model_.Reset(probe_.jacobian(), probe_.last_joints(), probe_.last_features());
        servo_.Start(target_);
        phase_ = Phase::kServoing;
      }
      break;
    case Phase::kServoing:
    case Phase::kDone: {
      // Re-target when the ball, seen again at the fixed pose, has clearly moved.
      if (request_.reach == ReachKind::kBall && ball_seen_frames_ >= 3 &&
          (p_RootBallSeen_ - p_RootBallTarget_).norm() > config_.retarget_m) {
        if (AimAtBall(p_RootBallSeen_, at_standoff_)) {
          p_RootBallTarget_ = p_RootBallSeen_;
          servo_.UpdateTarget(target_);
          if (phase_ == Phase::kDone) phase_ = Phase::kServoing;
        }
      }
      ServoInput in;
      in.dt_s = dt_s;
      for (int j = 0; j < kNumModelJoints; ++j)
        in.q_command(j) = arm_cmd_[static_cast<std::size_t>(j)];
      in.features = estimate_;
      in.jacobian = jacobian_;
      if (config_.jacobian == JacobianSource::kModelBroyden)
        in.jacobian += broyden_correction_.delta();
      JointVector next;
      ServoStatus s = servo_.Step(in, &next);
      // The waypoint passed, or out of the servo's reach: on to the pre-grasp point.
      if (at_standoff_ && (servo_.max_error_px() < config_.ball_target.standoff_px ||
                           (Finished(s) && s != ServoStatus::kFault))) {
        at_standoff_ = false;
        target_ = final_target_;
        servo_.UpdateTarget(target_);
        s = servo_.status();
      }
      for (int j = 0; j < kNumModelJoints; ++j) arm_desired_[static_cast<std::size_t>(j)] = next(j);
      arm_desired_[6] = fixed_wrist_yaw_;
      FromHead(reach_head_, &head_desired_);
      if (s == ServoStatus::kConverged && phase_ == Phase::kServoing) {
        Finish(Phase::kDone, Outcome::kSucceeded);
      } else if (Finished(s) && s != ServoStatus::kConverged) {
        Finish(Phase::kFailed, Outcome::kServoFailed);
      }
      break;
    }
    default:
      // Failed: hold.
      break;
  }
}

void Controller::ProcessFrame(const vision::StereoDetections& d, std::int64_t now_ns) {
  const double now_s = static_cast<double>(now_ns) * 1e-9;
  ++frames_;
  new_frame_ = true;
  const std::int64_t c0 = d.eyes[0].capture_ns, c1 = d.eyes[1].capture_ns;
  const std::int64_t capture = (c0 != 0 && c1 != 0) ? c0 / 2 + c1 / 2 : std::max(c0, c1);
  frame_capture_ns_ = capture;
  const double capture_s = static_cast<double>(capture) * 1e-9;

  // Markers.
  measurement_.capture_ns = capture;
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int e = 0; e < 2; ++e) {
      const vision::Detection& det =
          d.eyes[static_cast<std::size_t>(e)].objects[static_cast<std::size_t>(
              config_.marker_objects[static_cast<std::size_t>(m)])];
      const bool ok = det.found && det.fit_rms_px <= config_.max_fit_rms_px &&
                      det.border_fraction <= config_.max_marker_border_fraction &&
                      det.area_px >= config_.min_marker_area_px;
      const int i = FeatureIndex(m, 2 * e);
      measurement_.valid[static_cast<std::size_t>(i)] = ok;
      measurement_.valid[static_cast<std::size_t>(i + 1)] = ok;
      measurement_.features(i) = ok ? det.u_px : kNaN;
      measurement_.features(i + 1) = ok ? det.v_px : kNaN;
    }
  }

  if (locate_unseen_ && mode_ == Mode::kReach &&
      (phase_ == Phase::kServoing || phase_ == Phase::kDone)) {
    LocateUnseenMarkers();  // the head is at the fixed pose: the fixed rig's geometry holds
  }

  // The ball.
  BallObservation obs;
  obs.capture_ns = capture;
  bool ball_whole = true;
  for (int e = 0; e < 2; ++e) {
    const auto ei = static_cast<std::size_t>(e);
    const vision::Detection& det =
        d.eyes[ei].objects[static_cast<std::size_t>(config_.ball_object)];
    obs.seen[ei] = det.found && det.border_fraction <= config_.max_border_fraction;
    const double ellipse_area = std::numbers::pi * det.semi_major_px * det.semi_minor_px;
    ball_whole = ball_whole && obs.seen[ei] && det.border_fraction == 0.0 &&
                 static_cast<double>(det.area_px) >= config_.retarget_min_fill * ellipse_area;
    for (int m = 0; m < kNumMarkers && ball_whole; ++m) {
      const int i = FeatureIndex(m, 2 * e);
      const double gap =
          std::hypot(estimate_(i) - det.u_px, estimate_(i + 1) - det.v_px) - det.semi_major_px;
      ball_whole = !(gap < config_.retarget_hand_clearance_px);  // a NaN estimate: no marker
    }
    Eigen::Vector2d uv(det.u_px, det.v_px);
    if (obs.seen[ei] && config_.gaze.sphere_centre) {
      Eigen::Vector2d corrected;
      if (SphereCentreImage(intrinsics_, uv, det.semi_major_px, det.semi_minor_px, det.angle_rad,
                            &corrected)) {
        uv = corrected;
      }
    }
    obs.uv[ei] = uv;
    ball_uv_[2 * ei] = obs.seen[ei] ? uv.x() : kNaN;
    ball_uv_[2 * ei + 1] = obs.seen[ei] ? uv.y() : kNaN;
  }
  if (!head_history_.At(capture, &obs.head)) obs.head = ToHead(head_q_);
  gaze_.Observe(obs, now_s);
  std::array<double, 6> head_at_capture{};
  FromHead(obs.head, &head_at_capture);
  const StereoRig rig_at_capture =
      StereoRig::FromHead(kinematics_, torso_angles_, head_at_capture, intrinsics_);
  TriangulateMarkers(rig_at_capture);
  if (mode_ == Mode::kReach && ball_whole &&
      (phase_ == Phase::kServoing || phase_ == Phase::kDone)) {
    const Triangulation t = Triangulate(rig_at_capture, obs.uv);
    if (t.valid) {
      p_RootBallSeen_ = ball_seen_frames_ == 0 ? t.p_Root : 0.7 * p_RootBallSeen_ + 0.3 * t.p_Root;
      ++ball_seen_frames_;
    }
  }

  // Feature correction.
  if (config_.jacobian == JacobianSource::kBroyden) {
    JointVector q_c;
    if (!estimator_.JointsAt(capture, &q_c)) return;
    if (phase_ == Phase::kProbing) {
      probe_.Observe(now_s, capture_s, measurement_.features, measurement_.valid);
    } else if (broyden_model_.initialised()) {
      broyden_model_.Observe(q_c, measurement_.features, measurement_.valid);
    }
    return;
  }
  FeatureModel* model = model_.load(std::memory_order_acquire);
  JointVector q_c;
  estimator_.Correct(measurement_, now_ns, model, &q_c);
  // The arm's pose at the capture: learn from what the servo's motion shows (the head is back
  // at the fixed pose the model knows once servoing).
  if (mode_ == Mode::kReach && (phase_ == Phase::kServoing || phase_ == Phase::kDone) &&
      estimator_.JointsAt(capture, &q_c)) {
    PostToAdapter(q_c);
  }
  if (config_.jacobian == JacobianSource::kModelBroyden && phase_ == Phase::kServoing &&
      model != nullptr) {
    FeatureVector s_c;
    FeatureJacobian J_c;
    model->Predict(q_c, &s_c, &J_c);
    broyden_correction_.Observe(q_c, measurement_.features, measurement_.valid, J_c);
  }
}

void Controller::ChooseReachView() {
  reach_head_ = fixed_head_;
  reach_rig_ = fixed_rig_;
  FeatureModel* model = model_.load(std::memory_order_acquire);
  if (model == nullptr) return;
  if (mode_ == Mode::kReach && config_.reach_head == ReachHead::kCurrent &&
      config_.jacobian != JacobianSource::kBroyden && model->SetHead(head_q_)) {
    // Carried into these eyes, the model must still give every feature where the arm is (a
    // point the four networks disagree on may not triangulate): else the fixed pose.
    model->Predict(q_model_, &predicted_, nullptr);
    if (predicted_.allFinite()) {
      reach_head_ = ToHead(head_q_);
      reach_rig_ = StereoRig::FromHead(kinematics_, torso_angles_, head_q_, intrinsics_);
      return;
    }
  }
  std::array<double, 6> fixed_head{};
  FromHead(fixed_head_, &fixed_head);
  model->SetHead(fixed_head);
}

void Controller::TriangulateMarkers(const StereoRig& rig) {
  markers_seen_ = 0;
  for (int m = 0; m < kNumMarkers; ++m) {
    auto& p = p_RootMarkers_[static_cast<std::size_t>(m)];
    p = {kNaN, kNaN, kNaN};
    const int left = FeatureIndex(m, 0), right = FeatureIndex(m, 2);
    if (!measurement_.valid[static_cast<std::size_t>(left)] ||
        !measurement_.valid[static_cast<std::size_t>(right)]) {
      continue;
    }
    const StereoPoint uv{
        Eigen::Vector2d(measurement_.features(left), measurement_.features(left + 1)),
        Eigen::Vector2d(measurement_.features(right), measurement_.features(right + 1))};
    const Triangulation t = Triangulate(rig, uv);
    if (!t.valid || !(t.reprojection_rms_px <= kMaxMarkerReprojectionPx)) continue;
    p = {t.p_Root.x(), t.p_Root.y(), t.p_Root.z()};
    markers_seen_ |= 1u << m;
  }
}

void Controller::LocateUnseenMarkers() {
  constexpr double kMaxReprojectionPx = 1.5;
  markers_located_ +=
      control::LocateUnseenMarkers(reach_rig_, p_HandMarker_, config_.hand_fit_max_rms_m,
                                   kMaxReprojectionPx, &measurement_.features, &measurement_.valid);
}

void Controller::Publish(const ControllerWrite& write) {
  const std::int64_t now_ns = now_ns_;
  if (commanding_) {
    hal_status_ = Worse(hal_status_, write.status);
    if (starting_ && write.status != hal::Status::kOk) {
      // The groups refused direct mode (or the first set-points): the request cannot run.
      commanding_ = false;
      servo_.Stop();
      gaze_.Stop();
      if (babbling_ != nullptr) babbling_->Stop();
      babbling_ = nullptr;
      mode_ = Mode::kIdle;
      Finish(Phase::kFailed, Outcome::kHalError);
    } else {
      arm_cmd_ = write.arm;
      head_cmd_ = write.head;
      clamped_ = write.clamped_joints;
    }
    if (write.guarded) {
      ++guard_stops_;
      guard_clearance_ = write.guard_clearance;
      // A hold or a reach cannot go on: it stops where the guard held it. Babbling goes on
      // (the pose is given up when the arm does not get there).
      if (mode_ != Mode::kBabble && mode_ != Mode::kIdle && phase_ != Phase::kFailed) {
        StopArmAt(write.arm, Outcome::kGuarded);
      }
    }
  }
  ControllerStatus& st = status_out_.write_buffer();
  st.time_ns = now_ns;
  st.cycle = cycle_;
  st.mode = mode_;
  st.phase = phase_;
  st.outcome = outcome_;
  st.request_id = request_id_;
  st.done_id = done_id_;
  st.hal_status = hal_status_;
  st.faults = arm_state_->any_fault() | head_state_->any_fault();
  st.servo = servo_.status();
  st.servo_error_px = servo_.max_error_px();
  st.servo_rms_px = servo_.rms_error_px();
  st.servo_elapsed_s = servo_.elapsed_s();
  st.servo_steps = servo_.steps();
  st.converged_steps = servo_.converged_steps();
  st.converged_s = servo_.converged_s();
  st.gaze = gaze_.status();
  st.ball_known = gaze_.ball_known();
  const Eigen::Vector3d& p = gaze_.p_RootBall();
  Eigen::Vector3d mean;
  double spread = 0.0;
  int frames = 0;
  if (gaze_.centred_estimate(&mean, &spread, &frames)) {
    st.p_RootBall = {mean.x(), mean.y(), mean.z()};
  } else {
    st.p_RootBall = {p.x(), p.y(), p.z()};
  }
  st.ball_spread_m = spread;
  st.ball_frames = frames;
  st.markers_seen = markers_seen_;
  st.p_RootMarkers = p_RootMarkers_;
  st.arm = arm_q_;
  st.head = head_q_;
  st.frames = frames_;
  st.points_accepted = estimator_.accepted();
  st.points_rejected = estimator_.rejected();
  st.markers_located = markers_located_;
  st.telemetry_dropped = telemetry_->dropped();
  st.limited_joints = servo_.limited_joints();
  st.clamped_joints = clamped_;
  st.guard_stops = guard_stops_;
  st.guard_clearance = guard_clearance_;
  st.contacts = contacts_;
  st.last_contact_joint = last_contact_joint_;
  st.last_contact_error_deg = last_contact_error_deg_;
  st.broyden_updates = config_.jacobian == JacobianSource::kBroyden ? broyden_model_.updates()
                                                                    : broyden_correction_.updates();
  status_out_.Publish();

  VisionHints& h = hints_.write_buffer();
  h.time_ns = now_ns;
  h.valid = estimate_.allFinite();
  for (int i = 0; i < kNumFeatures; ++i) h.markers[static_cast<std::size_t>(i)] = estimate_(i);
  h.ball_valid = gaze_.ball_known();
  const StereoPoint& b = gaze_.predicted();
  h.ball = {b[0].x(), b[0].y(), b[1].x(), b[1].y()};
  hints_.Publish();

  if (!new_frame_ && cycle_ % static_cast<std::uint64_t>(config_.telemetry_decimation) != 0) return;
  TelemetryRecord& r = record_;
  r.time_ns = now_ns;
  r.cycle = cycle_;
  r.mode = mode_;
  r.phase = phase_;
  r.servo = servo_.status();
  r.gaze = gaze_.status();
  r.new_frame = new_frame_;
  r.frame_capture_ns = frame_capture_ns_;
  r.arm = arm_q_;
  r.commanding = commanding_;
  r.arm_command = arm_cmd_;
  r.head = head_q_;
  r.head_command = head_cmd_;
  for (int i = 0; i < kNumFeatures; ++i) {
    const auto k = static_cast<std::size_t>(i);
    r.estimate[k] = estimate_(i);
    r.target[k] = have_target_ ? target_.features(i) : kNaN;
    r.weights[k] = have_target_ ? target_.weights(i) + target_.secondary(i) * 0.5 : 0.0;
    r.measured[k] = new_frame_ && measurement_.valid[k] ? measurement_.features(i) : kNaN;
  }
  if (new_frame_) {
    r.ball_uv = ball_uv_;
  } else {
    r.ball_uv.fill(kNaN);
  }
  r.ball_known = st.ball_known;
  r.p_RootBall = st.ball_known ? st.p_RootBall : std::array<double, 3>{kNaN, kNaN, kNaN};
  if (new_frame_) {
    r.p_RootMarkers = p_RootMarkers_;
  } else {
    for (auto& unseen : r.p_RootMarkers) unseen = {kNaN, kNaN, kNaN};
  }
  r.error_px = servo_.max_error_px();
  r.rms_px = servo_.rms_error_px();
  r.limited_joints = servo_.limited_joints();
  telemetry_->TryPush(r);
}

bool MarkerSearchWindows(const VisionHints& hints, const std::array<int, 5>& marker_objects,
                         double half_size_px, std::array<vision::EyeWindows, 2>* windows) {
  if (!hints.valid) return false;
  *windows = {};
  for (int e = 0; e < 2; ++e) {
    for (int m = 0; m < kNumMarkers; ++m) {
      const double u = hints.markers[static_cast<std::size_t>(FeatureIndex(m, 2 * e))];
      const double v = hints.markers[static_cast<std::size_t>(FeatureIndex(m, 2 * e + 1))];
      const int object = marker_objects[static_cast<std::size_t>(m)];
      if (!std::isfinite(u) || !std::isfinite(v) || object < 0 || object >= vision::kMaxObjects)
        continue;
      (*windows)[static_cast<std::size_t>(e)][static_cast<std::size_t>(object)] =
          vision::SearchWindow::Around(u, v, half_size_px);
    }
  }
  return true;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::ControllerTunables>::Describe(Fields<control::ControllerTunables>* f) {
  using C = control::ControllerTunables;
  f->Add("servo", &C::servo, "Image servo");
  f->Add("gaze", &C::gaze, "Gaze controller");
  f->Add("max_fit_rms_px", &C::max_fit_rms_px, "Marker detections fitting worse are ignored [px]",
         Range{0.0, 100.0});
  f->Add("max_border_fraction", &C::max_border_fraction,
         "Ball detections with more of their outline on the image border are ignored",
         Range{0.0, 1.0});
  f->Add("max_marker_border_fraction", &C::max_marker_border_fraction,
         "Marker detections with more of their outline on the image border are ignored",
         Range{0.0, 1.0});
  f->Add("min_marker_area_px", &C::min_marker_area_px, "Smaller marker blobs are ignored [px]",
         Range{0, 100000});
  f->Add("retarget_min_fill", &C::retarget_min_fill,
         "A ball re-targets only when its blob fills this much of its ellipse (not occluded)",
         Range{0.0, 1.0});
  f->Add("retarget_hand_clearance_px", &C::retarget_hand_clearance_px,
         "... and when no hand marker is this close to its outline [px]", Range{0.0, 1000.0});
  f->Add("retarget_m", &C::retarget_m,
         "Re-target when the ball seen while reaching moved more than this [m]", Range{0.0, 10.0});
}

void Schema<control::ControllerConfig>::Describe(Fields<control::ControllerConfig>* f) {
  using C = control::ControllerConfig;
  f->Add("arm_side", &C::arm_side, "Which arm reaches");
  f->Add("fixed_head_deg", &C::fixed_head_deg,
         "Head pose the model was babbled with, where reaching happens (board order) [deg]");
  f->Add("fixed_wrist_yaw_deg", &C::fixed_wrist_yaw_deg,
         "Wrist yaw held while babbling and reaching [deg]", Range{-90.0, 90.0});
  f->Add("torso_deg", &C::torso_deg, "Torso angles when there is no torso group [deg]");
  f->Add("arm_box_min_deg", &C::arm_box_min_deg,
         "Lower corner of the servo's box for the six modelled joints [deg]; empty = limits");
  f->Add("arm_box_max_deg", &C::arm_box_max_deg, "Upper corner of the servo's box [deg]");
  f->Add("arm_limits", &C::arm_limits, "Set-point limiter of the arm");
  f->Add("head_limits", &C::head_limits, "Set-point limiter of the head");
  f->Include<control::ControllerTunables>(Tunable{});  // servo, gaze, detection gates
  f->Add("workspace_guard", &C::workspace_guard,
         "The arm's set-points and babbling's poses checked against the table and the body");
  f->Add("estimator", &C::estimator, "Feature estimator");
  f->Add("broyden", &C::broyden, "Broyden Jacobian update and probing");
  f->Add("ball_target", &C::ball_target, "Where the palm goes for the ball");
  f->Add("jacobian", &C::jacobian, "Servo Jacobian: model, model+broyden or broyden");
  f->Add("reach_head", &C::reach_head,
         "Where the head is while reaching: fixed (back at fixed_head_deg) or current (where the "
         "gaze left it, when the model can predict there; else fixed)");
  f->Add("ball_object", &C::ball_object, "Vision pipeline object index of the ball",
         Range{0, vision::kMaxObjects - 1});
  f->Add("marker_objects", &C::marker_objects,
         "Vision pipeline object indices of the five markers (feature model order)");
  f->Add("hand_markers_m", &C::hand_markers_m,
         "Marker centres in the hand frame [m]: an unseen marker is located from the seen ones "
         "while reaching (empty = off)");
  f->Add("hand_fit_max_rms_m", &C::hand_fit_max_rms_m,
         "A rigid hand fit worse than this locates no marker [m]", Range{0.0, 1.0});
  f->Add("posture_tolerance_deg", &C::posture_tolerance_deg, "A posture is reached within [deg]",
         Range{0.001, 30.0});
  f->Add("settle_velocity_deg_s", &C::settle_velocity_deg_s,
         "And settled when every joint is slower than this [deg/s]", Range{0.0, 1000.0});
  f->Add("settle_s", &C::settle_s, "For this long [s]", Range{0.0, 10.0});
  f->Add("contact_error_deg", &C::contact_error_deg,
         "An arm joint this far behind its set-point (holding, tracking, reaching) is a contact: "
         "stop where it is [deg]; 0 = off",
         Range{0.0, 90.0});
  f->Add("telemetry_decimation", &C::telemetry_decimation,
         "A telemetry record every this many cycles (and at every frame)", Range{1, 100000});
}
}  // namespace cubreach::config
