#include "apps/common/reach_session.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "control/forward_model.h"
#include "control/gaze/hand_gaze.h"
#include "control/servo/reach_target.h"
#include "kinematics/camera.h"
#include "kinematics/icub.h"
#include "vision/color_model.h"

namespace cubreach::demo {

namespace kin = cubreach::kinematics;
using control::kNumFeatures;
using control::kNumMarkers;

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

hal::JointGroup* Group(sim::SimRobot& robot, std::string_view name) {
  hal::JointGroup* g = robot.joint_group(name);
  if (g == nullptr)
    throw std::runtime_error(fmt::format("the simulated robot has no '{}' group", name));
  return g;
}

// The arm's simulated group, enabled in position mode.
sim::SimJointGroup* PositionModeArm(sim::SimRobot& robot, std::string_view group) {
  auto* arm = dynamic_cast<sim::SimJointGroup*>(Group(robot, group));
  if (arm == nullptr) throw std::runtime_error(fmt::format("'{}' is not a simulated group", group));
  if (!arm->enabled() && arm->Enable() != hal::Status::kOk)
    throw std::runtime_error(fmt::format("cannot enable the '{}' group", group));
  if (arm->SetControlMode(hal::ControlMode::kPosition) != hal::Status::kOk) {
    throw std::runtime_error(fmt::format("the '{}' group refuses position mode", group));
  }
  return arm;
}

// Steps the lock-step world until the arm's position-mode move is done (or `timeout_s`).
void MoveArm(sim::SimRobot& robot, const std::array<double, 7>& posture, double timeout_s) {
  sim::SimJointGroup* arm = PositionModeArm(robot, hal::kRightArm);
  if (arm->WritePositions(posture) != hal::Status::kOk)
    throw std::runtime_error("the arm refuses the posture");
  const std::int64_t step = 10'000'000;
  for (double t = 0.0; t < timeout_s; t += 0.01) {
    robot.Step(step);
    if (arm->motion_done()) break;
  }
  for (int i = 0; i < 20; ++i) robot.Step(step);  // let it settle
}

// The outline of object `object` in eye `eye`, or false.
bool Outline(const sim::GroundTruth& truth, int eye, int object, kin::ImageEllipse* e) {
  const auto ei = static_cast<std::size_t>(eye);
  if (object == kBallObject) {
    if (!truth.ball.present || !truth.ball.outline_valid[ei]) return false;
    *e = truth.ball.outline[ei];
    return true;
  }
  const auto& m = truth.markers.at(static_cast<std::size_t>(object - kFirstMarkerObject));
  const Eigen::Vector3d p_cam = truth.X_WorldCamera[ei].inverse() * m.p_World;
  return kin::ProjectSphere(truth.intrinsics, p_cam, m.radius, e);
}

void FillEllipse(cv::Mat* mask, const kin::ImageEllipse& e, double scale) {
  const int shift = 4;
  const double f = 1 << shift;
  cv::ellipse(*mask,
              cv::Point(static_cast<int>(std::lround(e.centre.x() * f)),
                        static_cast<int>(std::lround(e.centre.y() * f))),
              cv::Size(static_cast<int>(std::lround(e.semi_major * scale * f)),
                       static_cast<int>(std::lround(e.semi_minor * scale * f))),
              e.angle * 180.0 / std::numbers::pi, 0.0, 360.0, cv::Scalar(255), cv::FILLED,
              cv::LINE_8, shift);
}

const sim::PointTruth& PointOf(const sim::GroundTruth& truth, int object) {
  if (object == kBallObject) return truth.ball;
  return truth.markers.at(static_cast<std::size_t>(object - kFirstMarkerObject));
}

}  // namespace

std::vector<std::string> ObjectColourNames(const sim::Scenario& scenario) {
  if (scenario.robot.markers.size() != static_cast<std::size_t>(kNumMarkers)) {
    throw std::invalid_argument(
        fmt::format("the scenario's robot has {} markers; the demo needs {}",
                    scenario.robot.markers.size(), kNumMarkers));
  }
  std::vector<std::string> names{"ball"};
  for (const auto& m : scenario.robot.markers) names.push_back(m.name);
  return names;
}

vision::PipelineConfig DemoPipelineConfig(const sim::Scenario& scenario) {
  vision::PipelineConfig config;
  for (const std::string& name : ObjectColourNames(scenario)) {
    vision::ObjectConfig o;
    o.color = name;
    o.min_likelihood = 0.1;
    o.min_area_px = name == "ball" ? 20 : 6;
    config.objects.push_back(o);
  }
  return config;
}

cv::Mat TruthMask(const sim::GroundTruth& truth, int eye, int object, double shrink) {
  const hal::CameraIntrinsics& k = truth.intrinsics;
  cv::Mat mask(k.height, k.width, CV_8UC1, cv::Scalar(0));
  const sim::PointTruth& p = PointOf(truth, object);
  if (!p.visible(eye == 0 ? hal::Eye::kLeft : hal::Eye::kRight)) return {};
  kin::ImageEllipse e;
  if (!Outline(truth, eye, object, &e)) return {};
  FillEllipse(&mask, e, shrink);
  // Leave out whatever another object may cover: its whole outline, a little grown.
  const int num_objects = 1 + static_cast<int>(truth.markers.size());
  for (int other = 0; other < num_objects; ++other) {
    if (other == object) continue;
    kin::ImageEllipse o;
    if (!Outline(truth, eye, other, &o)) continue;
    // Only objects nearer the eye can hide this one.
    const Eigen::Vector3d eye_position =
        truth.X_WorldCamera[static_cast<std::size_t>(eye)].translation();
    if ((PointOf(truth, other).p_World - eye_position).norm() > (p.p_World - eye_position).norm())
      continue;
    cv::Mat cover(mask.size(), CV_8UC1, cv::Scalar(0));
    FillEllipse(&cover, o, 1.3);
    mask.setTo(0, cover);
  }
  return cv::countNonZero(mask) > 0 ? mask : cv::Mat{};
}

ColourLearningResult LearnColours(sim::SimRobot& robot,
                                  const std::vector<std::array<double, 7>>& arm_postures,
                                  double mask_shrink) {
  sim::Simulation& simulation = robot.simulation();
  const std::vector<std::string> names = ObjectColourNames(simulation.scenario());
  const int num_objects = static_cast<int>(names.size());
  std::vector<cv::Mat> images;
  std::vector<std::vector<cv::Mat>> masks(static_cast<std::size_t>(num_objects));
  ColourLearningResult result;
  hal::StereoFrame frame;
  sim::GroundTruth truth;
  for (const auto& posture : arm_postures) {
    MoveArm(robot, posture, 5.0);
    // The next frame rendered after the arm stopped.
    const std::uint64_t after = frame.sequence;
    bool got = false;
    for (int i = 0; i < 100 && !got; ++i) {
      robot.Step(5'000'000);
      got = simulation.WaitFrame(after, 0, &frame, &truth) == hal::Status::kOk;
    }
    if (!got) throw std::runtime_error("the simulation rendered no frame for colour learning");
    for (int eye = 0; eye < 2; ++eye) {
      images.push_back(frame.image(eye == 0 ? hal::Eye::kLeft : hal::Eye::kRight).clone());
      for (int o = 0; o < num_objects; ++o) {
        cv::Mat m = TruthMask(truth, eye, o, mask_shrink);
        if (m.empty()) m = cv::Mat(images.back().size(), CV_8UC1, cv::Scalar(0));
        masks[static_cast<std::size_t>(o)].push_back(m);
      }
    }
    if (result.sample.empty()) {
      result.sample = frame.left.clone();
      for (int o = 0; o < num_objects; ++o) {
        std::vector<std::vector<cv::Point>> contours;
        cv::findContours(masks[static_cast<std::size_t>(o)][0].clone(), contours, cv::RETR_EXTERNAL,
                         cv::CHAIN_APPROX_NONE);
        cv::drawContours(result.sample, contours, -1, cv::Scalar(255, 255, 255), 1);
      }
    }
    ++result.views;
  }
  cv::Mat all;
  cv::hconcat(images, all);
  for (int o = 0; o < num_objects; ++o) {
    cv::Mat mask;
    cv::hconcat(masks[static_cast<std::size_t>(o)], mask);
    vision::ColorModel model = vision::LearnColor(all, mask, names[static_cast<std::size_t>(o)]);
    model.source = fmt::format("simulator '{}', {} rendered stereo views, ground-truth masks",
                               simulation.scenario().name, result.views);
    result.pixels.push_back(static_cast<int>(model.pixels));
    result.database.Put(std::move(model));
  }
  return result;
}

void HoldArm(sim::SimRobot& robot, kin::Side side) {
  sim::SimJointGroup* arm = PositionModeArm(robot, ArmGroup(side));
  hal::JointState state;
  state.Resize(arm->num_joints());
  if (arm->Read(&state) != hal::Status::kOk ||
      arm->WritePositions({state.position.data(), state.position.size()}) != hal::Status::kOk)
    throw std::runtime_error(fmt::format("the '{}' group cannot hold its posture", arm->name()));
}

std::string_view ArmGroup(kin::Side arm) {
  return arm == kin::Side::kLeft ? hal::kLeftArm : hal::kRightArm;
}

std::vector<std::array<double, 3>> HandMarkerPositions(const sim::Scenario& scenario,
                                                       kin::Side arm) {
  std::vector<std::array<double, 3>> positions;
  for (const auto& m : scenario.robot.markers)
    positions.push_back(arm == kin::Side::kLeft ? kin::MirroredHandPoint(m.position) : m.position);
  return positions;
}

control::OracleModelConfig OracleConfig(const sim::Scenario& scenario,
                                        const std::array<double, 6>& head_rad, double wrist_yaw_rad,
                                        kin::Side arm) {
  control::OracleModelConfig c;
  c.arm = arm;
  for (int i = 0; i < 3; ++i)
    c.torso[static_cast<std::size_t>(i)] =
        scenario.robot.torso_deg[static_cast<std::size_t>(i)] * kDegToRad;
  c.wrist_yaw = wrist_yaw_rad;
  c.head = head_rad;
  c.intrinsics = sim::EyeIntrinsics(scenario.cameras);
  const auto names = ObjectColourNames(scenario);  // checks the marker count
  const auto positions = HandMarkerPositions(scenario, arm);
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = positions[static_cast<std::size_t>(m)];
    c.p_HandMarker[static_cast<std::size_t>(m)] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  return c;
}

// ----- LockStepRig -----

LockStepRig::LockStepRig(sim::SimRobot* robot, vision::Pipeline* pipeline,
                         const control::ControllerConfig& config, const RigOptions& options)
    : robot_(robot),
      pipeline_(pipeline),
      options_(options),
      arm_side_(config.arm_side),
      period_ns_(static_cast<std::int64_t>(std::llround(options.control_period_s * 1e9))) {
  if (period_ns_ <= 0) throw std::invalid_argument("control period must be positive");
  if (robot_->simulation().options().paced)
    throw std::invalid_argument("the rig needs a lock-step simulation");
  hal::JointGroup* arm = Group(*robot_, ArmGroup(arm_side_));
  hal::JointGroup* head = Group(*robot_, hal::kHead);
  hal::JointGroup* torso = robot_->joint_group(hal::kTorso);
  for (hal::JointGroup* g : {arm, head}) {
    if (!g->enabled() && g->Enable() != hal::Status::kOk) {
      throw std::runtime_error(fmt::format("cannot enable the '{}' group", g->name()));
    }
  }
  controller_ = std::make_unique<control::Controller>(config, robot_->simulation().kinematics(),
                                                      robot_->simulation().scene().eye_intrinsics,
                                                      arm, head, torso);
  cycle_ = std::make_unique<control::ControllerCycle>(controller_.get(), arm, head);
  truth_ = robot_->simulation().world().MakeGroundTruth();
  in_flight_.reserve(64);
  telemetry_.reserve(1 << 16);
}

LockStepRig::~LockStepRig() = default;

void LockStepRig::AttachAdapter(control::ForwardModelAdapter* adapter) {
  adapter_ = adapter;
  controller_->AttachAdapter(adapter);
}

void LockStepRig::StartRecording() {
  telemetry_.clear();
  truth_log_.clear();
  recording_ = true;
}

void LockStepRig::Step() {
  const std::int64_t now = robot_->now_ns();
  // Detections whose time has come, as the vision thread would have published them.
  std::size_t due = 0;
  while (due < in_flight_.size() && in_flight_[due].deliver_ns <= now) ++due;
  if (due > 0) {
    controller_->detections().Write(in_flight_[due - 1].detections);
    in_flight_.erase(in_flight_.begin(), in_flight_.begin() + static_cast<std::ptrdiff_t>(due));
  }
  cycle_->Run(now, options_.control_period_s);  // read, controller, limit, write
  robot_->Step(period_ns_);
  last_step_end_ns_ = robot_->now_ns();
  Vision();
  control::TelemetryRecord record;
  while (controller_->PopTelemetry(&record)) {
    if (recording_) telemetry_.push_back(record);
  }
  controller_->PollStatus(&status_);
}

void LockStepRig::Vision() {
  if (robot_->simulation().WaitFrame(frame_.sequence, 0, &frame_, &truth_) != hal::Status::kOk)
    return;
  std::array<vision::EyeWindows, 2> windows{};
  auto& hints = controller_->hints();
  hints.Update();
  const bool use_windows =
      options_.search_windows &&
      control::MarkerSearchWindows(hints.read_buffer(), controller_->config().marker_objects,
                                   options_.window_half_size_px, &windows);
  vision::StereoDetections detections;
  pipeline_->Detect(frame_, use_windows ? &windows : nullptr, &detections);
  ++frames_processed_;
  // What the controller posted up to this frame (it posts on each frame it takes).
  if (adapter_ != nullptr) adapter_->Process();
  last_detections_ = detections;
  const std::int64_t capture = frame_.capture_ns();
  in_flight_.push_back(
      {capture + static_cast<std::int64_t>(std::llround(options_.vision_latency_s * 1e9)),
       detections});
  if (recording_) {
    FrameTruth t;
    t.time_ns = capture;
    const std::vector<sim::MarkerTruth>& markers = truth_.hand_markers(arm_side_);
    for (int m = 0; m < kNumMarkers; ++m) {
      const auto& mk = markers[static_cast<std::size_t>(m)];
      t.markers[static_cast<std::size_t>(m)] = {mk.uv[0].x(), mk.uv[0].y(), mk.uv[1].x(),
                                                mk.uv[1].y()};
    }
    t.p_WorldBall = {truth_.ball.p_World.x(), truth_.ball.p_World.y(), truth_.ball.p_World.z()};
    const Eigen::Vector3d& palm = markers[0].p_World;
    t.p_WorldPalm = {palm.x(), palm.y(), palm.z()};
    truth_log_.push_back(t);
  }
}

bool LockStepRig::RunUntil(const std::function<bool(const control::ControllerStatus&)>& done,
                           double timeout_s, const std::function<void()>& each) {
  const double end = now_s() + timeout_s;
  while (now_s() < end) {
    Step();
    if (each) each();
    if (done(status_)) return true;
    if (!robot_->simulation().healthy()) {
      throw std::runtime_error("the simulation failed: " + robot_->simulation().failure());
    }
  }
  return false;
}

bool LockStepRig::Request(control::ModeRequest request, double timeout_s,
                          const std::function<void()>& each) {
  if (last_step_end_ns_ >= 0 && robot_->now_ns() != last_step_end_ns_) {
    // Another rig's controller has moved the robot since this one last cycled: its set-points
    // are stale (a hold would see a joint far behind them: a contact). Idle first, so that the
    // request starts again from the measured joints, and drop the frames it had in flight.
    in_flight_.clear();
    control::ModeRequest idle;
    idle.mode = control::Mode::kIdle;
    idle.id = next_id_++;
    if (!controller_->RequestMode(idle))
      throw std::runtime_error("the controller's request queue is full");
  }
  request.id = next_id_++;
  if (!controller_->RequestMode(request))
    throw std::runtime_error("the controller's request queue is full");
  const std::uint64_t id = request.id;
  return RunUntil([id](const control::ControllerStatus& s) { return s.done_id == id; }, timeout_s,
                  each);
}

// ----- pictures -----

namespace {
void DrawEye(cv::Mat* image, const vision::EyeDetections& d,
             const std::array<double, kNumFeatures>* targets, int eye) {
  const int scale = 2;
  cv::resize(*image, *image, cv::Size(), scale, scale, cv::INTER_NEAREST);
  const int shift = 4;
  const double f = scale * (1 << shift);
  // Pixel centre u of the small image is at scale·u + (scale − 1)/2 in the enlarged one.
  auto point = [&](double u, double v) {
    const double g = 1 << shift, o = 0.5 * (scale - 1);
    return cv::Point(static_cast<int>(std::lround((scale * u + o) * g)),
                     static_cast<int>(std::lround((scale * v + o) * g)));
  };
  for (int o = 0; o < d.num_objects; ++o) {
    const vision::Detection& det = d.objects[static_cast<std::size_t>(o)];
    if (!det.found) continue;
    const bool ball = o == kBallObject;
    const cv::Scalar colour = ball ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 200, 0);
    // The fitted ellipse (D3.5 Fig. 5b for the ball), and its centre.
    cv::ellipse(*image, point(det.u_px, det.v_px),
                cv::Size(static_cast<int>(std::lround(det.semi_major_px * f)),
                         static_cast<int>(std::lround(det.semi_minor_px * f))),
                det.angle_rad * 180.0 / std::numbers::pi, 0, 360, colour, ball ? 2 : 1, cv::LINE_AA,
                shift);
    if (!ball)
      cv::circle(*image, point(det.u_px, det.v_px), 4 << shift, cv::Scalar(0, 255, 0), 1,
                 cv::LINE_AA, shift);
  }
  if (targets != nullptr) {
    for (int m = 0; m < kNumMarkers; ++m) {
      const double u = (*targets)[static_cast<std::size_t>(control::FeatureIndex(m, 2 * eye))];
      const double v = (*targets)[static_cast<std::size_t>(control::FeatureIndex(m, 2 * eye + 1))];
      if (!std::isfinite(u) || !std::isfinite(v)) continue;
      const cv::Point p(static_cast<int>(std::lround(scale * u + 0.5 * (scale - 1))),
                        static_cast<int>(std::lround(scale * v + 0.5 * (scale - 1))));
      cv::drawMarker(*image, p, cv::Scalar(255, 80, 0), cv::MARKER_CROSS, 14, 2, cv::LINE_AA);
    }
  }
}
}  // namespace

Pictures TakePictures(sim::Simulation& simulation, const hal::StereoFrame& frame,
                      const vision::StereoDetections& detections,
                      const std::array<double, kNumFeatures>* targets) {
  Pictures p;
  sim::Snapshot snapshot = simulation.TakeSnapshot();
  p.world = snapshot.world.clone();
  p.left = (frame.left.empty() ? snapshot.left : frame.left).clone();
  p.right = (frame.right.empty() ? snapshot.right : frame.right).clone();
  DrawEye(&p.left, detections.eyes[0], targets, 0);
  DrawEye(&p.right, detections.eyes[1], targets, 1);
  return p;
}

// ----- reach episodes -----

namespace {
std::array<double, 3> ToArray(const Eigen::Vector3d& v) {
  return {v.x(), v.y(), v.z()};
}
}  // namespace

bool GoHome(LockStepRig& rig, const std::array<double, 7>& home, double timeout_s) {
  control::ModeRequest hold;
  hold.mode = control::Mode::kHold;
  hold.has_arm_target = true;
  hold.arm_target = home;
  hold.has_head_target = true;
  for (int j = 0; j < 6; ++j)
    hold.head_target[static_cast<std::size_t>(j)] = rig.controller().fixed_head()(j);
  return rig.Request(hold, timeout_s);
}

bool PutBallAside(sim::World& world) {
  return world.SetBallPosition(sim::Simulation::BallAside(world.scenario()));
}

bool PlaceBall(LockStepRig& rig, const std::array<double, 7>& home, double timeout_s,
               const Eigen::Vector3d& p_World) {
  sim::World& world = rig.simulation().world();
  PutBallAside(world);
  GoHome(rig, home, timeout_s);
  return world.SetBallPosition(p_World);
}

BallTrack TrackBall(LockStepRig& rig, double timeout_s) {
  BallTrack t;
  control::ModeRequest track;
  track.mode = control::Mode::kTrack;
  const double t0 = rig.now_s();
  t.tracked = rig.Request(track, timeout_s);
  t.time_s = rig.now_s() - t0;
  const control::ControllerStatus& s = rig.status();
  t.p_RootBall = Eigen::Vector3d(s.p_RootBall[0], s.p_RootBall[1], s.p_RootBall[2]);
  t.spread_m = s.ball_spread_m;
  t.known = t.tracked || s.ball_known;
  return t;
}

ReachResult RunReach(LockStepRig& rig, const std::array<double, 7>& home,
                     const ReachOptions& options, int index,
                     const Eigen::Vector3d* p_RootBallGiven) {
  ReachResult r;
  r.index = index;
  control::Controller& controller = rig.controller();
  const control::ControllerConfig& config = controller.config();
  const kin::IcubKinematics& kinematics = rig.simulation().kinematics();

  GoHome(rig, home, options.home_timeout_s);

  const sim::GroundTruth truth0 = rig.simulation().Truth();
  r.p_WorldBall = ToArray(truth0.ball.p_World);
  const Eigen::Vector3d p_RootBallTrue = kinematics.X_RootWorld() * truth0.ball.p_World;

  Eigen::Vector3d p_RootBall = p_RootBallTrue;
  if (p_RootBallGiven == nullptr) {
    const BallTrack track = TrackBall(rig, options.track_timeout_s);
    r.tracked = track.tracked;
    r.track_time_s = track.time_s;
    p_RootBall = track.p_RootBall;
    r.triangulation_spread_m = track.spread_m;
    if (!track.known) {
      r.outcome = control::Outcome::kNoBall;
      return r;
    }
  } else {
    p_RootBall = *p_RootBallGiven;
    r.tracked = true;
  }
  r.p_WorldBallEstimate = ToArray(kinematics.X_WorldRoot() * p_RootBall);
  r.triangulation_error_m = (p_RootBall - p_RootBallTrue).norm();

  const std::array<double, 7> servo_start = options.servo_start.value_or(home);
  if (options.predict && controller.model() != nullptr) {
    // The lock-step rig runs the controller on this thread: the model is free between steps.
    r.prediction = control::PredictBallReach(
        controller.model(), config.servo, controller.arm_box_min(), controller.arm_box_max(),
        Eigen::Map<const control::JointVector>(servo_start.data()), controller.fixed_rig(),
        p_RootBall, kinematics.X_RootWorld().linear(), config.ball_target, options.prediction);
    if (r.prediction && !r.prediction->reachable) {
      const auto& names = rig.robot().joint_group(ArmGroup(config.arm_side))->joint_names();
      r.refused = "unreachable: " +
                  control::DescribeReachPrediction(*r.prediction, {names.begin(), names.end()});
      r.outcome = control::Outcome::kServoFailed;
      r.servo = r.prediction->status;
      r.image_error_px = r.prediction->error_px;
      r.steps = 0;
      r.time_s = 0.0;
      const sim::GroundTruth truth = rig.simulation().Truth();
      r.hand_ball_distance_m =
          (truth.hand_markers(config.arm_side)[0].p_World - truth.ball.p_World).norm();
      r.hand_target_distance_m = kNaN;
      r.true_image_error_px = kNaN;
      if (options.pictures) {
        r.start = TakePictures(rig.simulation(), rig.last_frame(), rig.last_detections(), nullptr);
        r.end = r.start;
      }
      return r;
    }
  }

  control::ModeRequest reach;
  reach.mode = control::Mode::kReach;
  reach.reach = control::ReachKind::kBall;
  reach.has_arm_target = true;
  reach.arm_target = servo_start;
  reach.has_ball = true;
  reach.p_RootBall = ToArray(p_RootBall);
  rig.StartRecording();
  bool pictured = false;
  auto each = [&] {
    if (options.pictures && !pictured && rig.status().phase == control::Phase::kServoing &&
        rig.last_frame().sequence > 0) {
      r.start = TakePictures(rig.simulation(), rig.last_frame(), rig.last_detections(), nullptr);
      pictured = true;
    }
  };
  r.steps = 0;
  r.time_s = 0.0;
  for (r.attempts = 1;; ++r.attempts) {
    rig.Request(reach, options.reach_timeout_s, each);
    const control::ControllerStatus& s = rig.status();
    // Until convergence, or for the whole servo when it did not converge.
    r.steps += s.converged_steps >= 0 ? s.converged_steps : s.servo_steps;
    r.time_s += s.converged_steps >= 0 ? s.converged_s : s.servo_elapsed_s;
    const bool stalled = s.outcome == control::Outcome::kServoFailed &&
                         (s.servo == control::ServoStatus::kOutOfReach ||
                          s.servo == control::ServoStatus::kNoProgress);
    if (!stalled || r.attempts >= options.attempts) break;
  }
  rig.StopRecording();
  const control::ControllerStatus& s = rig.status();
  r.head_from_fixed_deg = 0.0;
  for (std::size_t j = 0; j < r.head_deg.size(); ++j) {
    r.head_deg[j] = s.head[j] * 180.0 / std::numbers::pi;
    r.head_from_fixed_deg = std::max(
        r.head_from_fixed_deg, std::fabs(s.head[j] - controller.fixed_head()(static_cast<int>(j))) *
                                   180.0 / std::numbers::pi);
  }
  r.outcome = s.outcome;
  r.servo = s.servo;
  r.image_error_px = s.servo_error_px;
  r.telemetry = rig.telemetry();
  r.frame_truth = rig.frame_truth();
  r.target.fill(kNaN);
  if (!r.telemetry.empty()) r.target = r.telemetry.back().target;

  const sim::GroundTruth truth1 = rig.simulation().Truth();
  r.ball_displacement_m = (truth1.ball.p_World - truth0.ball.p_World).norm();
  const sim::MarkerTruth& palm_truth = truth1.hand_markers(config.arm_side)[0];
  const Eigen::Vector3d palm_World = palm_truth.p_World;
  r.hand_ball_distance_m = (palm_World - truth1.ball.p_World).norm();
  const Eigen::Vector3d approach_World(config.ball_target.approach_world[0],
                                       config.ball_target.approach_world[1],
                                       config.ball_target.approach_world[2]);
  const control::BallTarget bt = control::MakeBallTarget(
      controller.fixed_rig(), p_RootBall, kinematics.X_RootWorld().linear() * approach_World,
      config.ball_target);
  r.hand_target_distance_m =
      bt.valid ? (kinematics.X_WorldRoot() * bt.p_RootPalm - palm_World).norm() : kNaN;
  // The palm marker's true image against its targets, where the cameras are at the fixed pose.
  r.true_image_error_px = 0.0;
  for (int e = 0; e < 2; ++e) {
    const Eigen::Vector2d target(r.target[static_cast<std::size_t>(2 * e)],
                                 r.target[static_cast<std::size_t>(2 * e + 1)]);
    r.true_image_error_px = std::max(r.true_image_error_px,
                                     (palm_truth.uv[static_cast<std::size_t>(e)] - target).norm());
  }
  if (!std::isfinite(r.true_image_error_px)) r.true_image_error_px = kNaN;
  r.success = r.outcome == control::Outcome::kSucceeded &&
              s.servo == control::ServoStatus::kConverged &&
              std::isfinite(r.hand_target_distance_m) &&
              r.hand_target_distance_m < options.success_distance_m;
  if (options.pictures) {
    r.end = TakePictures(rig.simulation(), rig.last_frame(), rig.last_detections(), &r.target);
    if (!pictured) r.start = r.end;
  }
  return r;
}

// ----- reachable balls -----

std::array<double, 7> BabblingBoxCentre(const control::BabblingConfig& babbling) {
  std::array<double, 7> centre{};
  for (std::size_t j = 0; j < babbling.box_min_deg.size(); ++j)
    centre[j] = 0.5 * (babbling.box_min_deg[j] + babbling.box_max_deg[j]) * kDegToRad;
  centre[6] = babbling.wrist_yaw_deg * kDegToRad;
  return centre;
}

BallReachability::BallReachability(const sim::Scenario& scenario,
                                   const control::ControllerConfig& config,
                                   const ReachableOptions& reachable)
    : config_(config),
      kinematics_(sim::ScenarioKinematics(scenario.robot)),
      ball_radius_m_(scenario.ball.radius),
      table_z_(scenario.table.top_centre[2]) {
  std::array<double, 6> head{};
  for (int i = 0; i < 6; ++i)
    head[static_cast<std::size_t>(i)] =
        config.fixed_head_deg[static_cast<std::size_t>(i)] * kDegToRad;
  oracle_ = std::make_unique<control::OracleModel>(
      kinematics_,
      OracleConfig(scenario, head, config.fixed_wrist_yaw_deg * kDegToRad, config.arm_side));
  const auto joints =
      kin::ArmBoardJoints(config.arm_side, kin::ParseHardwareVersion(scenario.robot.arm_version));
  for (int j = 0; j < control::kNumModelJoints; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const double margin = config.arm_limits.position_margin_deg * kDegToRad;
    lo_(j) = joints[k].min_position + margin;
    hi_(j) = joints[k].max_position - margin;
    if (config.arm_box_min_deg.size() == 6)
      lo_(j) = std::max(lo_(j), config.arm_box_min_deg[k] * kDegToRad);
    if (config.arm_box_max_deg.size() == 6)
      hi_(j) = std::min(hi_(j), config.arm_box_max_deg[k] * kDegToRad);
  }
  start_ = 0.5 * (lo_ + hi_);
  if (reachable.servo_start) {
    for (int j = 0; j < control::kNumModelJoints; ++j)
      start_(j) = std::clamp((*reachable.servo_start)[static_cast<std::size_t>(j)], lo_(j), hi_(j));
  }
  pinned_rad_ = (config.servo.limit_margin_deg + reachable.pinned_deg) * kDegToRad;
}

BallReachability::~BallReachability() = default;

bool BallReachability::Reachable(const Eigen::Vector3d& p_World,
                                 control::JointVector* posture) const {
  control::OracleModel& oracle = *oracle_;  // Predict caches; not shared across threads
  const Eigen::Vector3d approach_World(config_.ball_target.approach_world[0],
                                       config_.ball_target.approach_world[1],
                                       config_.ball_target.approach_world[2]);
  const Eigen::Vector3d approach_Root =
      kinematics_.X_RootWorld().linear() * approach_World.normalized();
  const hal::CameraIntrinsics k = oracle.config().intrinsics;
  const Eigen::Vector3d p_Root = kinematics_.X_RootWorld() * p_World;
  // Wholly in view of both eyes, with room around it.
  for (int e = 0; e < 2; ++e) {
    kin::ImageEllipse outline;
    if (!kin::ProjectSphere(k, oracle.rig().X_CameraRoot[static_cast<std::size_t>(e)] * p_Root,
                            ball_radius_m_, &outline))
      return false;
    const double margin = outline.semi_major + 8.0;
    if (!(outline.centre.x() > margin && outline.centre.x() < k.width - margin &&
          outline.centre.y() > margin && outline.centre.y() < k.height - margin))
      return false;
  }
  // Reachable: the oracle servo converges there from the box centre, clear of ball and table.
  const control::BallTarget target =
      control::MakeBallTarget(oracle.rig(), p_Root, approach_Root, config_.ball_target);
  if (!target.valid) return false;
  control::ImageServo servo;
  control::ServoConfig sc = config_.servo;
  // Exactly reachable: with exact features the servo gets there to a tenth of its tolerance.
  // A ball whose point lies just beyond the box's edge would pass at the tolerance itself,
  // and the servo on the robot, with vision's noise, then stalls a fraction of a pixel away.
  sc.converged_px = 0.1 * config_.servo.converged_px;
  servo.Configure(sc, lo_, hi_);
  servo.Start(target.servo);
  control::JointVector q = start_, cmd = start_;
  control::ServoInput in;
  in.dt_s = 0.004;
  control::ServoStatus status = control::ServoStatus::kRunning;
  for (int i = 0; i < 6000 && status == control::ServoStatus::kRunning; ++i) {
    oracle.Predict(q, &in.features, &in.jacobian);
    in.q_command = cmd;
    control::JointVector next;
    status = servo.Step(in, &next);
    cmd = next;
    q += (1.0 - std::exp(-in.dt_s * 60.0)) * (cmd - q);
  }
  if (status != control::ServoStatus::kConverged) return false;
  const auto num_pinned =
      ((q - lo_).array() < pinned_rad_ || (hi_ - q).array() < pinned_rad_).count();
  if (num_pinned > control::kNumModelJoints - 3) return false;
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  oracle.MarkerPositions(q, &markers);
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3d w = kinematics_.X_WorldRoot() * markers[static_cast<std::size_t>(m)];
    if ((w - p_World).norm() <= ball_radius_m_ + 0.012 || w.z() <= table_z_ + 0.012) return false;
  }
  // The palm marker must be seen at the end (it is what the servo's error is measured on).
  control::FeatureVector s;
  oracle.Predict(q, &s, nullptr);
  if (!(kin::InImage(k, s.segment<2>(0)) && kin::InImage(k, s.segment<2>(2)))) return false;
  if (posture != nullptr) *posture = q;
  return true;
}

Eigen::Vector3d HandMarkerCentroid(const sim::Scenario& scenario, kin::Side arm) {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (const auto& m : HandMarkerPositions(scenario, arm)) p += Eigen::Vector3d(m[0], m[1], m[2]);
  return p / static_cast<double>(scenario.robot.markers.size());
}

std::array<double, 6> HeadLookingAtHand(const sim::Scenario& scenario,
                                        const control::ControllerConfig& config,
                                        const std::array<double, 7>& arm,
                                        const std::array<double, 6>& from_deg) {
  const kin::IcubKinematics kinematics = sim::ScenarioKinematics(scenario.robot);
  std::array<double, kin::kTorsoJoints> torso{};
  for (std::size_t i = 0; i < torso.size(); ++i) torso[i] = scenario.robot.torso_deg[i] * kDegToRad;
  const auto joints = kin::HeadBoardJoints(kin::ParseHardwareVersion(scenario.robot.head_version));
  control::HeadVector lo, hi;
  const double margin = config.head_limits.position_margin_deg * kDegToRad;
  for (int j = 0; j < 6; ++j) {
    lo(j) = joints[static_cast<std::size_t>(j)].min_position + margin;
    hi(j) = joints[static_cast<std::size_t>(j)].max_position - margin;
  }
  control::GazeController gaze;
  gaze.Configure(kinematics, torso, sim::EyeIntrinsics(scenario.cameras), lo, hi, config.gaze);
  const control::KinematicHandGaze aim(kinematics, config.arm_side, torso,
                                       HandMarkerCentroid(scenario, config.arm_side), gaze);
  std::array<double, 6> from{};
  for (std::size_t j = 0; j < 6; ++j) from[j] = from_deg[j] * kDegToRad;
  std::array<double, 6> head = aim.HeadFor(arm, from);
  for (double& h : head) h /= kDegToRad;
  return head;
}

std::vector<Eigen::Vector3d> SampleReachableBalls(const sim::Scenario& scenario,
                                                  const control::ControllerConfig& config,
                                                  int count, std::uint64_t seed,
                                                  const ReachableOptions& reachable) {
  return SampleReachableBalls(scenario, {{config, reachable}}, count, seed, TableArea{});
}

std::vector<Eigen::Vector3d> SampleReachableBalls(
    const sim::Scenario& scenario,
    const std::vector<std::pair<control::ControllerConfig, ReachableOptions>>& configs, int count,
    std::uint64_t seed, const TableArea& area) {
  std::vector<std::unique_ptr<BallReachability>> checks;
  for (const auto& [config, reachable] : configs)
    checks.push_back(std::make_unique<BallReachability>(scenario, config, reachable));
  const double z = scenario.table.top_centre[2] + scenario.ball.radius;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(area.x_min, area.x_max), uy(area.y_min, area.y_max);
  std::vector<Eigen::Vector3d> balls;
  for (int attempt = 0; attempt < 200 * count && static_cast<int>(balls.size()) < count;
       ++attempt) {
    const Eigen::Vector3d p_World(ux(rng), uy(rng), z);
    for (const auto& check : checks) {
      if (!check->Reachable(p_World)) continue;
      balls.push_back(p_World);
      break;
    }
  }
  if (static_cast<int>(balls.size()) < count) {
    throw std::runtime_error(
        fmt::format("found only {} reachable ball positions of {} asked", balls.size(), count));
  }
  return balls;
}

}  // namespace cubreach::demo
