#include "apps/cubreachd/activities.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "apps/cubreachd/reach_target.h"
#include "control/forward_model.h"
#include "control/servo/reach_prediction.h"
#include "sim/sim_robot.h"
#include "vision/pipeline.h"

namespace cubreach::daemon {

namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

hal::JointGroup* RequiredGroup(hal::Robot& robot, std::string_view name) {
  hal::JointGroup* group = robot.joint_group(name);
  if (group == nullptr) {
    throw std::runtime_error(
        fmt::format("tracking and reaching need a '{}' joint group; the {} backend has none", name,
                    robot.backend()));
  }
  return group;
}

// The model is only valid where it was babbled: head pose, held wrist yaw, torso, markers.
control::ControllerConfig ControllerConfigFor(const app::DaemonConfig& config,
                                              const control::ForwardModel* model) {
  control::ControllerConfig c = config.controller;
  c.arm_limits = config.limits;
  c.head_limits = config.limits;
  if (model == nullptr) return c;
  const control::DatasetHeader& setup = model->setup();
  for (std::size_t i = 0; i < setup.head_rad.size(); ++i)
    c.fixed_head_deg[i] = setup.head_rad[i] * kDegPerRad;
  for (std::size_t i = 0; i < setup.torso_rad.size(); ++i)
    c.torso_deg[i] = setup.torso_rad[i] * kDegPerRad;
  c.fixed_wrist_yaw_deg = setup.held_joint.position_rad * kDegPerRad;
  c.hand_markers_m.clear();
  for (const control::DatasetMarker& marker : setup.markers)
    c.hand_markers_m.push_back(marker.p_hand_m);
  return c;
}

// The dataset's set-up: the arm's joints, the head pose, torso and wrist yaw babbling holds,
// the cameras and the markers (names from the vision objects, positions from the controller).
control::DatasetHeader DatasetHeaderFor(const app::DaemonConfig& config, const hal::Robot& robot,
                                        const control::ControllerConfig& controller,
                                        const hal::CameraIntrinsics& intrinsics) {
  control::DatasetHeader h;
  h.SetHeadMoves(config.babbling.head_moves());
  h.robot = robot.backend();
  const hal::JointGroup* arm = robot.joint_group(hal::kRightArm);
  const auto names = arm->joint_names();
  for (int j = 0; j < control::kNumModelJoints; ++j)
    h.joint_names.push_back(names[static_cast<std::size_t>(j)]);
  h.held_joint.name = names[6];
  h.held_joint.position_rad = config.babbling.wrist_yaw_deg * kRadPerDeg;
  for (std::size_t j = 0; j < h.head_rad.size(); ++j)
    h.head_rad[j] = controller.fixed_head_deg[j] * kRadPerDeg;
  for (std::size_t j = 0; j < h.torso_rad.size(); ++j)
    h.torso_rad[j] = controller.torso_deg[j] * kRadPerDeg;
  h.cameras = {control::DatasetCamera::FromIntrinsics(intrinsics),
               control::DatasetCamera::FromIntrinsics(intrinsics)};
  if (controller.hand_markers_m.size() != static_cast<std::size_t>(control::kNumMarkers)) {
    throw std::runtime_error(fmt::format(
        "controller.hand_markers_m: babbling needs the {} markers' positions in the hand frame "
        "(in the vision objects' order), {} given",
        control::kNumMarkers, controller.hand_markers_m.size()));
  }
  for (int m = 0; m < control::kNumMarkers; ++m) {
    const auto k = static_cast<std::size_t>(m);
    h.markers.push_back({config.vision.objects.at(k + 1).color, controller.hand_markers_m[k]});
  }
  return h;
}

}  // namespace

// The simulator knows its robot's placement and versions; other backends are the iCub's.
kinematics::IcubKinematics KinematicsOf(hal::Robot& robot) {
  if (auto* sim_robot = dynamic_cast<sim::SimRobot*>(&robot)) {
    return sim_robot->simulation().kinematics();
  }
  return kinematics::IcubKinematics{};
}

const char* ToString(ActivityEnd end) {
  switch (end) {
    case ActivityEnd::kReachSucceeded:
      return "succeeded";
    case ActivityEnd::kReachFailed:
      return "failed";
    case ActivityEnd::kBabblingDone:
      return "babbling done";
    case ActivityEnd::kTrainingDone:
      return "training done";
    case ActivityEnd::kTrainingFailed:
      return "training failed";
    case ActivityEnd::kNone:
      break;
  }
  return "none";
}

Activities::Activities(const app::DaemonConfig& config, hal::Robot* robot,
                       hal::StereoCamera* cameras, rt::EventLog* events)
    : config_(config), robot_(robot), cameras_(cameras), events_(events) {
  hal::JointGroup* arm = RequiredGroup(*robot_, hal::kRightArm);
  hal::JointGroup* head = RequiredGroup(*robot_, hal::kHead);
  hal::JointGroup* torso = robot_->joint_group(hal::kTorso);
  StartModel start = LoadStartModel(config.model);
  std::unique_ptr<vision::Pipeline> pipeline;
  if (!config.vision.colors.empty()) pipeline = VisionWorker::MakePipeline(config.vision);
  control::ControllerConfig controller = ControllerConfigFor(config, start.model.get());
  controller.ball_object = 0;
  controller.marker_objects = {1, 2, 3, 4, 5};
  intrinsics_ =
      cameras_ != nullptr ? cameras_->intrinsics(hal::Eye::kLeft) : hal::CameraIntrinsics{};
  kinematics_ = KinematicsOf(*robot_);
  controller_ =
      std::make_unique<control::Controller>(controller, kinematics_, intrinsics_, arm, head, torso);
  vision_ = std::make_unique<VisionWorker>(config.vision, std::move(pipeline), cameras_, events_,
                                           controller_->detections(), controller_->hints(),
                                           controller.marker_objects);
  // The centre of the servo's box (the babbling box), with the wrist at its held yaw.
  for (int j = 0; j < control::kNumModelJoints; ++j) {
    servo_start_[static_cast<std::size_t>(j)] =
        0.5 * (controller_->arm_box_min()(j) + controller_->arm_box_max()(j));
  }
  servo_start_[6] = controller.fixed_wrist_yaw_deg * kRadPerDeg;
  record_.estimate.fill(0.0);

  std::unique_ptr<control::DatasetWriter> writer;
  if (!config.model.dataset.empty()) {
    if (config.vision.objects.size() != 6) {
      throw std::runtime_error("model.dataset: babbling needs vision (vision.objects)");
    }
    writer = std::make_unique<control::DatasetWriter>(
        config.model.dataset, DatasetHeaderFor(config, *robot_, controller, intrinsics_));
    control::BabblingConfig babbling = config.babbling;
    babbling.marker_objects = {1, 2, 3, 4, 5};
    if (babbling.gaze_follows_hand) {
      // The head looks at the markers' centroid at each pose (DatasetHeaderFor has checked
      // that there are five).
      Eigen::Vector3d p_HandCentroid = Eigen::Vector3d::Zero();
      for (const auto& p : controller.hand_markers_m) {
        p_HandCentroid += Eigen::Vector3d(p[0], p[1], p[2]);
      }
      p_HandCentroid /= static_cast<double>(controller.hand_markers_m.size());
      hand_gaze_ = std::make_unique<control::KinematicHandGaze>(
          controller_->kinematics(), controller.arm_side, controller_->torso_angles(),
          p_HandCentroid, controller_->gaze());
    }
    babbler_ = std::make_unique<control::Babbler>(
        babbling, arm->limits(), nullptr, std::array{intrinsics_, intrinsics_}, hand_gaze_.get(),
        &controller_->workspace_guard());
  }
  store_ = std::make_unique<ModelStore>(config, controller_.get(), std::move(start),
                                        std::move(writer), babbler_.get());
}

Activities::~Activities() {
  StopVision();
}

control::ModeRequest Activities::MakeRequest(control::Mode mode) {
  control::ModeRequest request;
  request.mode = mode;
  request.id = next_id_++;
  return request;
}

void Activities::RequestPoseReach(const std::array<double, control::kNumFeatures>& features) {
  control::ModeRequest reach = MakeRequest(control::Mode::kReach);
  reach.reach = control::ReachKind::kPose;
  reach.pose_features = features;
  reach.has_arm_target = config_.activities.servo_from_box_centre;
  reach.arm_target = servo_start_;
  (void)controller_->RequestMode(reach);
  requested_ = control::Mode::kReach;
  open_id_ = reach.id;
}

void Activities::Enter(SupervisorState state, std::int64_t babble_poses) {
  open_id_ = 0;
  unpredictable_pose_ = false;
  showing_ = Showing::kNone;
  switch (state) {
    case SupervisorState::kBabbling: {
      if (babbler_ == nullptr) return;  // the supervisor only babbles with a dataset
      controller_->AttachBabbler(babbler_.get(),
                                 babble_poses > 0 ? babble_poses : config_.babbling.num_poses);
      control::ModeRequest babble = MakeRequest(control::Mode::kBabble);
      babble.babble_first_index = store_->next_pose();
      contacts_logged_ = 0;  // the babbler counts from its start
      (void)controller_->RequestMode(babble);
      requested_ = control::Mode::kBabble;
      open_id_ = babble.id;
      return;
    }
    case SupervisorState::kTraining:
      // Started by Service, off the loop; the daemon holds the arm meanwhile.
      store_->RequestTraining();
      break;
    case SupervisorState::kTracking: {
      // The arm to where a reach starts, meanwhile: the last babbling pose may leave the hand
      // in front of the ball (or against it), and the gaze would follow what it lets be seen.
      control::ModeRequest track = MakeRequest(control::Mode::kTrack);
      track.has_arm_target = config_.activities.servo_from_box_centre;
      track.arm_target = servo_start_;
      (void)controller_->RequestMode(track);
      requested_ = control::Mode::kTrack;
      return;
    }
    case SupervisorState::kReaching: {
      reach_goal_.Update();
      const ReachGoal& goal = reach_goal_.read_buffer();
      reach_started_ns_ = robot_->now_ns();
      if (goal.aim == ReachGoal::Aim::kPoseShown) {
        // Shown first: the arm to the posture, the head to where the model was babbled.
        control::ModeRequest show = MakeRequest(control::Mode::kHold);
        show.has_arm_target = true;
        std::copy(goal.joints.begin(), goal.joints.end(), show.arm_target.begin());
        show.arm_target[6] = servo_start_[6];
        show.has_head_target = true;
        for (std::size_t j = 0; j < show.head_target.size(); ++j)
          show.head_target[j] = controller_->config().fixed_head_deg[j] * kRadPerDeg;
        (void)controller_->RequestMode(show);
        requested_ = control::Mode::kHold;
        showing_ = Showing::kMoving;
        show_id_ = show.id;
        return;
      }
      if (goal.aim != ReachGoal::Aim::kBall && goal.aim != ReachGoal::Aim::kPoint) {
        std::array<double, control::kNumFeatures> features = goal.features;
        if (goal.aim == ReachGoal::Aim::kPosePredicted) {
          // With the loop's model as it is now (adapted online, maybe), so that the targets
          // are where the servo's own prediction puts the markers at that posture.
          control::FeatureModel* model = controller_->model();
          control::FeatureVector s =
              control::FeatureVector::Constant(std::numeric_limits<double>::quiet_NaN());
          if (model != nullptr) {
            model->Predict(Eigen::Map<const control::JointVector>(goal.joints.data()), &s, nullptr);
          }
          if (!s.allFinite()) {
            unpredictable_pose_ = true;
            return;
          }
          Eigen::Map<control::FeatureVector>(features.data()) = s;
        }
        RequestPoseReach(features);
        return;
      }
      control::ModeRequest reach = MakeRequest(control::Mode::kReach);
      reach.reach = control::ReachKind::kBall;
      // The point asked for; or the ball as the tracking triangulated it; without one, the
      // controller's own gaze.
      reach.has_ball = goal.aim == ReachGoal::Aim::kPoint || status_.ball_known;
      reach.p_RootBall = goal.aim == ReachGoal::Aim::kPoint ? goal.point : status_.p_RootBall;
      reach.has_arm_target = config_.activities.servo_from_box_centre;
      reach.arm_target = servo_start_;
      (void)controller_->RequestMode(reach);
      requested_ = control::Mode::kReach;
      open_id_ = reach.id;
      return;
    }
    default:
      break;
  }
  // The daemon's postures take over; the controller is no longer cycled (and its last
  // features no longer recorded, nor this cycle's published).
  has_record_ = false;
  cycled_ = false;
  model_output_valid_ = false;
  if (requested_ != control::Mode::kIdle) {
    (void)controller_->RequestMode(MakeRequest(control::Mode::kIdle));
    requested_ = control::Mode::kIdle;
  }
}

ActivityEnd Activities::Cycle(const rt::CycleInfo& cycle, SupervisorState state,
                              const control::ControllerInputs& inputs,
                              control::ControllerCommands* commands) {
  *commands = {};
  if (state == SupervisorState::kTraining) {
    switch (store_->TakeTrainingEnd()) {
      case TrainingEnd::kDone:
        return ActivityEnd::kTrainingDone;
      case TrainingEnd::kFailed:
        return ActivityEnd::kTrainingFailed;
      case TrainingEnd::kNone:
        break;
    }
    return ActivityEnd::kNone;
  }
  if (state == SupervisorState::kReaching && std::exchange(unpredictable_pose_, false)) {
    if (events_ != nullptr) {
      events_->Post(log::Level::kWarn,
                    "reach failed at cycle {}: the model predicts no image point at the pose",
                    static_cast<double>(cycle.cycle));
    }
    return ActivityEnd::kReachFailed;
  }
  // On the robot's clock (the simulator's time in lock-step).
  const std::int64_t now = robot_->now_ns();
  control::ControllerInputs in = inputs;
  in.now_ns = now;
  controller_->Cycle(in, commands);
  cycled_ = true;
  if (state == SupervisorState::kBabbling && babbler_ != nullptr && events_ != nullptr) {
    const control::BabblerStats b = babbler_->stats();
    if (b.contacts > contacts_logged_) {
      contacts_logged_ = b.contacts;
      const auto names = robot_->joint_group(hal::kRightArm)->joint_names();
      const std::string_view joint =
          b.last_contact_joint >= 0 && static_cast<std::size_t>(b.last_contact_joint) < names.size()
              ? std::string_view(names[static_cast<std::size_t>(b.last_contact_joint)])
              : std::string_view("?");
      events_->Post(log::Level::kWarn,
                    "babbling: contact at cycle {:.0f}: {} {:.1f} deg behind its set-point; "
                    "backed off, on to the next pose ({:.0f} so far)",
                    static_cast<double>(cycle.cycle), joint, b.last_contact_error_deg,
                    static_cast<double>(b.contacts));
    }
  }
  if (state == SupervisorState::kReaching && showing_ != Showing::kNone) {
    const ActivityEnd end = CycleShowing(cycle);
    if (end != ActivityEnd::kNone) return end;
  }
  if (open_id_ == 0 && showing_ == Showing::kNone) return ActivityEnd::kNone;
  if (state == SupervisorState::kBabbling) {
    if (status_.done_id != open_id_) return ActivityEnd::kNone;
    open_id_ = 0;
    if (events_ != nullptr) {
      events_->Post(
          status_.phase == control::Phase::kFailed ? log::Level::kWarn : log::Level::kInfo,
          "babbling ended at cycle {} (phase {})", static_cast<double>(cycle.cycle),
          control::ToString(status_.phase));
    }
    return ActivityEnd::kBabblingDone;
  }
  if (open_id_ != 0 && status_.done_id == open_id_) {
    open_id_ = 0;
    const bool succeeded = status_.outcome == control::Outcome::kSucceeded;
    if (events_ != nullptr) {
      if (succeeded) {
        events_->Post(log::Level::kInfo, "reach succeeded at cycle {}: error {} px after {} s",
                      static_cast<double>(cycle.cycle), status_.servo_error_px,
                      status_.servo_elapsed_s);
      } else if (status_.outcome == control::Outcome::kContact) {
        events_->Post(log::Level::kWarn,
                      "reach stopped at cycle {} by a contact: arm joint {} {} deg behind its "
                      "set-point; the arm holds where it is",
                      static_cast<double>(cycle.cycle),
                      static_cast<double>(status_.last_contact_joint),
                      status_.last_contact_error_deg);
      } else {
        events_->Post(log::Level::kWarn,
                      "reach failed at cycle {} (outcome {}, servo {}): error {} px",
                      static_cast<double>(cycle.cycle), control::ToString(status_.outcome),
                      control::ToString(status_.servo), status_.servo_error_px);
      }
    }
    return succeeded ? ActivityEnd::kReachSucceeded : ActivityEnd::kReachFailed;
  }
  if (static_cast<double>(now - reach_started_ns_) * 1e-9 > config_.activities.reach_timeout_s) {
    open_id_ = 0;
    const bool was_showing = std::exchange(showing_, Showing::kNone) != Showing::kNone;
    if (events_ != nullptr && was_showing) {
      events_->Post(log::Level::kWarn,
                    "reach failed at cycle {}: the posture to show was not held still within "
                    "{} s (the hand against something?)",
                    static_cast<double>(cycle.cycle), config_.activities.reach_timeout_s);
    } else if (events_ != nullptr) {
      events_->Post(log::Level::kWarn,
                    "reach failed at cycle {}: not done after {} s (error {} px)",
                    static_cast<double>(cycle.cycle), config_.activities.reach_timeout_s,
                    status_.servo_error_px);
    }
    return ActivityEnd::kReachFailed;
  }
  return ActivityEnd::kNone;
}

void Activities::Publish(const control::ControllerWrite& write) {
  if (!std::exchange(cycled_, false)) return;
  controller_->Publish(write);
  (void)controller_->PollStatus(&status_);
  while (controller_->PopTelemetry(&record_)) has_record_ = true;
  // The fault monitor checks what the servo acts on: the model's (bias-corrected) features.
  model_output_valid_ = has_record_ && has_model() && status_.mode == control::Mode::kReach &&
                        status_.phase == control::Phase::kServoing;
}

ActivityEnd Activities::CycleShowing(const rt::CycleInfo& cycle) {
  // Frames seen at the posture, settled, before its features are taken: the estimator's
  // bias takes a fraction of each frame's innovation, and the targets are these frames' mean.
  constexpr std::uint64_t kSettleFrames = 5;
  constexpr int kSampleFrames = 10;
  // `format`: a literal with the cycle's {} (the event log keeps the pointer, formats later).
  const auto fail = [&](const char* format) {
    showing_ = Showing::kNone;
    if (events_ != nullptr)
      events_->Post(log::Level::kWarn, format, static_cast<double>(cycle.cycle));
    return ActivityEnd::kReachFailed;
  };
  if (showing_ == Showing::kMoving) {
    if (status_.done_id != show_id_) return ActivityEnd::kNone;
    if (status_.phase == control::Phase::kFailed)
      return fail("reach failed at cycle {}: the arm refused the shown posture");
    if (status_.phase != control::Phase::kSettled) return ActivityEnd::kNone;
    showing_ = Showing::kLooking;
    show_frames_at_settle_ = status_.frames;
    show_points_at_settle_ = status_.points_accepted;
    show_samples_ = 0;
    show_sum_.fill(0.0);
    return ActivityEnd::kNone;
  }
  if (status_.phase != control::Phase::kSettled) {
    showing_ = Showing::kMoving;  // moved again (pushed?): look again once it settles
    return ActivityEnd::kNone;
  }
  if (!has_record_ || !record_.new_frame ||
      status_.frames < show_frames_at_settle_ + kSettleFrames) {
    return ActivityEnd::kNone;
  }
  for (std::size_t k = 0; k < show_sum_.size(); ++k) show_sum_[k] += record_.estimate[k];
  if (++show_samples_ < kSampleFrames) return ActivityEnd::kNone;
  if (status_.points_accepted == show_points_at_settle_) {
    return fail("reach failed at cycle {}: no hand marker was seen at the shown posture");
  }
  std::array<double, control::kNumFeatures> features{};
  for (std::size_t k = 0; k < features.size(); ++k) features[k] = show_sum_[k] / show_samples_;
  if (!std::all_of(features.begin(), features.end(), [](double x) { return std::isfinite(x); })) {
    return fail("reach failed at cycle {}: the model predicts no image point at the shown posture");
  }
  showing_ = Showing::kNone;
  if (events_ != nullptr) {
    events_->Post(log::Level::kInfo,
                  "reach pose: targets seen at the posture ({} points in {} frames); servoing "
                  "from cycle {}",
                  static_cast<double>(status_.points_accepted - show_points_at_settle_),
                  static_cast<double>(status_.frames - show_frames_at_settle_),
                  static_cast<double>(cycle.cycle));
  }
  RequestPoseReach(features);
  return ActivityEnd::kNone;
}

double Activities::vision_age_s() const {
  return vision_->age_s(robot_->now_ns());
}

bool Activities::SetReachTarget(const Request& request, std::string* error) {
  ReachGoal goal;
  std::filesystem::path resolved = request.file;
  const std::filesystem::path& file = request.file;
  if (request.target == ReachTarget::kPoint) {
    goal.aim = ReachGoal::Aim::kPoint;
    goal.point = request.point;
  } else if (request.target == ReachTarget::kPose) {
    try {
      const PoseTargetFile pose =
          LoadRequestedPoseFile(config_.activities.targets_dir, file, &resolved);
      if (pose.joints_deg) {
        const control::JointVector q =
            PoseJoints(resolved, pose, controller_->arm_box_min(), controller_->arm_box_max());
        goal.aim = pose.shown() ? ReachGoal::Aim::kPoseShown : ReachGoal::Aim::kPosePredicted;
        Eigen::Map<control::JointVector>(goal.joints.data()) = q;
      } else {
        goal.aim = ReachGoal::Aim::kPoseFeatures;
        Eigen::Map<control::FeatureVector>(goal.features.data()) =
            PoseFeaturesFromPoints(resolved, pose, intrinsics_, intrinsics_);
      }
    } catch (const std::exception& e) {
      *error = e.what();
      return false;
    }
  }
  reach_goal_.Write(goal);
  reach_target_text_ = goal.aim == ReachGoal::Aim::kBall ? std::string("ball")
                       : goal.aim == ReachGoal::Aim::kPoint
                           ? fmt::format("point ({:.3f}, {:.3f}, {:.3f}) m", goal.point[0],
                                         goal.point[1], goal.point[2])
                           : "pose " + resolved.string();
  if (goal.aim == ReachGoal::Aim::kPoseShown) reach_target_text_ += " (shown)";
  return true;
}

bool Activities::PredictBallReach(const control::ControllerStatus& status,
                                  const control::ServoConfig& servo, std::string* why) {
  if (!config_.activities.predict_reach || !status.ball_known) return true;
  const std::unique_ptr<control::ForwardModel> model = store_->PlanningCopy();
  if (model == nullptr) return true;
  const std::array<double, 7>& start =
      config_.activities.servo_from_box_centre ? servo_start_ : status.arm;
  control::ReachPredictionOptions options;
  options.unreachable_px = config_.activities.unreachable_px;
  // The controller's target, from the parts of it that never change after construction.
  const std::optional<control::ReachPrediction> p = control::PredictBallReach(
      model.get(), servo, controller_->arm_box_min(), controller_->arm_box_max(),
      Eigen::Map<const control::JointVector>(start.data()), controller_->fixed_rig(),
      Eigen::Vector3d(status.p_RootBall.data()), kinematics_.X_RootWorld().linear(),
      controller_->config().ball_target, options);
  if (!p) return true;  // the reach fails with its own reason
  const auto names = robot_->joint_group(hal::kRightArm)->joint_names();
  last_prediction_ = control::DescribeReachPrediction(*p, {names.begin(), names.end()});
  if (p->reachable) return true;
  *why = "unreachable: " + last_prediction_;
  return false;
}

nlohmann::json Activities::Info() const {
  nlohmann::json info = store_->Info();
  const VisionStats vision = vision_->Stats();
  info["reach_target"] = reach_target_text_;
  if (!last_prediction_.empty()) info["last_reach_prediction"] = last_prediction_;
  info["cameras"] = cameras_ != nullptr ? config_.cameras.backend : "none";
  info["vision"] = {{"running", vision.running},
                    {"colors", vision.colors},
                    {"reloads", vision.reloads},
                    {"frames", vision.frames},
                    {"grab_timeouts", vision.grab_timeouts},
                    {"cameras_failed", vision.cameras_failed},
                    {"camera_error", vision.camera_error},
                    {"detect_ms_max", vision.detect_ms_max}};
  return info;
}

}  // namespace cubreach::daemon
