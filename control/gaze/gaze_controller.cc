#include "control/gaze/gaze_controller.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <Eigen/Cholesky>

#include "kinematics/icub.h"

namespace cubreach::control {

namespace kin = cubreach::kinematics;

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
using HeadArray = std::array<double, kin::kHeadJoints>;

HeadArray ToArray(const HeadVector& q) {
  HeadArray a{};
  for (int i = 0; i < kin::kHeadJoints; ++i) a[static_cast<std::size_t>(i)] = q(i);
  return a;
}
}  // namespace

const char* ToString(GazeStatus status) {
  switch (status) {
    case GazeStatus::kIdle:
      return "idle";
    case GazeStatus::kSearching:
      return "searching";
    case GazeStatus::kTracking:
      return "tracking";
    case GazeStatus::kCentred:
      return "centred";
  }
  return "?";
}

void GazeController::Configure(const kin::IcubKinematics& kinematics,
                               const std::array<double, kin::kTorsoJoints>& torso,
                               const hal::CameraIntrinsics& intrinsics, const HeadVector& lo,
                               const HeadVector& hi, const GazeConfig& config) {
  if (!((hi - lo).minCoeff() >= 0.0)) throw std::invalid_argument("gaze: inverted head box");
  Validate(config);
  kinematics_ = kinematics;
  torso_ = torso;
  intrinsics_ = intrinsics;
  lo_ = lo;
  hi_ = hi;
  config_ = config;
  Reset();
}

void GazeController::Validate(const GazeConfig& config) {
  if (!(config.gain_per_s > 0.0) || !(config.max_velocity_deg_s > 0.0) ||
      !(config.centred_px > 0.0) || !(config.default_range_m > 0.0) || config.average_frames < 1 ||
      config.average_frames > kMaxAverage) {
    throw std::invalid_argument(
        "gaze: gains, speed, tolerance and range must be positive, "
        "average_frames in [1, 32]");
  }
}

void GazeController::Retune(const GazeConfig& config) {
  if (config.average_frames != config_.average_frames) num_samples_ = next_sample_ = 0;
  config_ = config;
}

void GazeController::Reset() {
  status_ = GazeStatus::kIdle;
  ball_known_ = stereo_known_ = false;
  last_ = {};
  last_seen_s_ = -1e9;
  centred_since_s_ = -1.0;
  frame_error_px_ = {-1.0, -1.0};
  num_samples_ = next_sample_ = 0;
}

void GazeController::Start(double now_s) {
  (void)now_s;
  status_ = ball_known_ ? GazeStatus::kTracking : GazeStatus::kSearching;
  centred_since_s_ = -1.0;
  num_samples_ = next_sample_ = 0;
  has_fixation_ = false;
}

void GazeController::Observe(const BallObservation& obs, double now_s) {
  const HeadArray head = ToArray(obs.head);
  const StereoRig rig = StereoRig::FromHead(kinematics_, torso_, head, intrinsics_);
  const Eigen::Vector2d centre(intrinsics_.cx, intrinsics_.cy);
  for (int e = 0; e < 2; ++e) {
    const auto ei = static_cast<std::size_t>(e);
    frame_error_px_[ei] = obs.seen[ei] ? (obs.uv[ei] - centre).norm() : -1.0;
  }
  if (obs.seen[0] && obs.seen[1]) {
    const Triangulation t = Triangulate(rig, obs.uv);
    if (t.valid) {
      last_ = t;
      p_RootBall_ = t.p_Root;
      ball_known_ = stereo_known_ = true;
      last_seen_s_ = now_s;
    }
  } else if (obs.seen[0] || obs.seen[1]) {
    const int e = obs.seen[0] ? 0 : 1;
    const auto ei = static_cast<std::size_t>(e);
    const Eigen::Isometry3d& X = rig.X_RootCamera[ei];
    const double range =
        stereo_known_ ? (p_RootBall_ - X.translation()).norm() : config_.default_range_m;
    const Eigen::Vector3d d_cam((obs.uv[ei].x() - intrinsics_.cx) / intrinsics_.fx,
                                (obs.uv[ei].y() - intrinsics_.cy) / intrinsics_.fy, 1.0);
    p_RootBall_ = X.translation() + range * (X.linear() * d_cam.normalized());
    ball_known_ = true;
    last_seen_s_ = now_s;
  }
  if (status_ == GazeStatus::kIdle) return;
  const bool centred = obs.seen[0] && obs.seen[1] && last_.valid &&
                       frame_error_px_[0] < config_.centred_px &&
                       frame_error_px_[1] < config_.centred_px;
  if (!centred) {
    centred_since_s_ = -1.0;
    num_samples_ = next_sample_ = 0;
    if (status_ == GazeStatus::kCentred) status_ = GazeStatus::kTracking;
    return;
  }
  if (centred_since_s_ < 0.0) centred_since_s_ = now_s;
  samples_[static_cast<std::size_t>(next_sample_)] = last_.p_Root;
  next_sample_ = (next_sample_ + 1) % config_.average_frames;
  num_samples_ = std::min(num_samples_ + 1, config_.average_frames);
  if (now_s - centred_since_s_ + 1e-9 >= config_.centred_hold_s &&
      num_samples_ >= std::min(3, config_.average_frames)) {
    status_ = GazeStatus::kCentred;
  }
  if (status_ == GazeStatus::kCentred) {
    has_fixation_ = centred_estimate(&fixation_mean_, &fixation_spread_m_, &fixation_frames_);
  }
}

bool GazeController::centred_estimate(Eigen::Vector3d* mean, double* spread_m, int* frames) const {
  if (num_samples_ == 0) return false;
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (int i = 0; i < num_samples_; ++i) m += samples_[static_cast<std::size_t>(i)];
  m /= num_samples_;
  double s2 = 0.0;
  for (int i = 0; i < num_samples_; ++i)
    s2 += (samples_[static_cast<std::size_t>(i)] - m).squaredNorm();
  *mean = m;
  *spread_m = std::sqrt(s2 / num_samples_);
  *frames = num_samples_;
  return true;
}

bool GazeController::fixation_estimate(Eigen::Vector3d* mean, double* spread_m, int* frames) const {
  if (!has_fixation_) return false;
  *mean = fixation_mean_;
  *spread_m = fixation_spread_m_;
  *frames = fixation_frames_;
  return true;
}

bool GazeController::Velocity(const HeadVector& q_measured, const HeadVector& q_command,
                              const Eigen::Vector3d& p_Root, double gain, double rest_gain,
                              HeadVector* velocity_out, StereoPoint* predicted) const {
  const HeadArray q = ToArray(q_measured);
  Eigen::Matrix<double, 4, kin::kHeadJoints> J;
  Eigen::Vector4d e;
  for (int eye = 0; eye < 2; ++eye) {
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, kin::kHeadJoints> Je;
    if (!HeadImageJacobian(kinematics_, torso_, q, eye, intrinsics_, p_Root, &uv, &Je)) {
      return false;
    }
    (*predicted)[static_cast<std::size_t>(eye)] = uv;
    J.block<2, kin::kHeadJoints>(2 * eye, 0) = Je;
    e.segment<2>(2 * eye) = Eigen::Vector2d(intrinsics_.cx, intrinsics_.cy) - uv;
  }
  J.col(kin::kNeckRoll).setZero();  // held: rolling the head does not help to look at a point
  HeadVector rest = HeadVector::Zero();
  rest(kin::kEyesTilt) =
      rest_gain * (config_.eyes_tilt_rest_deg * kDegToRad - q_command(kin::kEyesTilt));
  rest(kin::kEyesVersion) =
      rest_gain * (config_.eyes_version_rest_deg * kDegToRad - q_command(kin::kEyesVersion));
  // A joint at its box edge that the law drives further out is taken out and the rest solved
  // again: clamping afterwards would leave the image error wherever the clamp bites.
  using HeadMatrix = Eigen::Matrix<double, kin::kHeadJoints, kin::kHeadJoints>;
  std::uint32_t frozen = 1u << kin::kNeckRoll;
  HeadVector& velocity = *velocity_out;
  velocity.setZero();
  for (int iteration = 0; iteration < kin::kHeadJoints; ++iteration) {
    Eigen::Matrix<double, 4, kin::kHeadJoints> Jf = J;
    HeadVector rest_f = rest;
    for (int j = 0; j < kin::kHeadJoints; ++j) {
      if ((frozen >> j) & 1u) {
        Jf.col(j).setZero();
        rest_f(j) = 0.0;
      }
    }
    const Eigen::Matrix4d A =
        Jf * Jf.transpose() + config_.damping_px * config_.damping_px * Eigen::Matrix4d::Identity();
    const Eigen::Matrix<double, kin::kHeadJoints, 4> Jpinv =
        Jf.transpose() * A.ldlt().solve(Eigen::Matrix4d::Identity());
    HeadMatrix N = HeadMatrix::Identity() - Jpinv * Jf;
    for (int j = 0; j < kin::kHeadJoints; ++j) {
      if ((frozen >> j) & 1u) {
        N.row(j).setZero();
        N.col(j).setZero();
      }
    }
    velocity = gain * (Jpinv * e) + N * rest_f;
    std::uint32_t more = 0;
    for (int j = 0; j < kin::kHeadJoints; ++j) {
      if ((frozen >> j) & 1u) continue;
      if ((q_command(j) >= hi_(j) - 1e-9 && velocity(j) > 0.0) ||
          (q_command(j) <= lo_(j) + 1e-9 && velocity(j) < 0.0)) {
        more |= 1u << j;
      }
    }
    if (more == 0) break;
    frozen |= more;
  }
  for (int j = 0; j < kin::kHeadJoints; ++j) {
    if ((frozen >> j) & 1u) velocity(j) = 0.0;
  }
  return true;
}

HeadVector GazeController::PostureLookingAt(const Eigen::Vector3d& p_Root,
                                            const HeadVector& from) const {
  // Newton steps of the same law: a unit gain step solves the linearised centring at once.
  HeadVector q = from.cwiseMax(lo_).cwiseMin(hi_);
  StereoPoint predicted;
  for (int i = 0; i < 12; ++i) {
    HeadVector velocity;
    if (!Velocity(q, q, p_Root, 1.0, 1.0, &velocity, &predicted)) break;
    const HeadVector next = (q + velocity).cwiseMax(lo_).cwiseMin(hi_);
    if (!next.allFinite()) break;
    q = next;
  }
  return q;
}

GazeStatus GazeController::Step(double now_s, double dt_s, const HeadVector& q_measured,
                                const HeadVector& q_command, HeadVector* q_next) {
  *q_next = q_command;
  if (status_ == GazeStatus::kIdle) return status_;
  if (!ball_known_ || now_s - last_seen_s_ > config_.lost_after_s) {
    status_ = GazeStatus::kSearching;
    centred_since_s_ = -1.0;
    return status_;
  }
  if (status_ == GazeStatus::kSearching) status_ = GazeStatus::kTracking;

  HeadVector velocity;
  if (!Velocity(q_measured, q_command, p_RootBall_, config_.gain_per_s, config_.rest_gain_per_s,
                &velocity, &predicted_)) {
    return status_;  // behind an eye: hold until a frame says better
  }
  HeadVector step = dt_s * velocity;
  const double max_step = config_.max_velocity_deg_s * kDegToRad * dt_s;
  const double largest = step.cwiseAbs().maxCoeff();
  if (largest > max_step && largest > 0.0) step *= max_step / largest;
  const HeadVector next = (q_command + step).cwiseMax(lo_).cwiseMin(hi_);
  if (next.allFinite()) *q_next = next;
  return status_;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::GazeConfig>::Describe(Fields<control::GazeConfig>* f) {
  using C = control::GazeConfig;
  f->Add("gain_per_s", &C::gain_per_s, "Image-error gain [1/s]", Range{0.01, 100.0});
  f->Add("damping_px", &C::damping_px, "Damping of the pseudo-inverse [px/rad]", Range{0.0, 1e4});
  f->Add("rest_gain_per_s", &C::rest_gain_per_s,
         "Gain of the secondary task that centres the eyes in the head [1/s]", Range{0.0, 100.0});
  f->Add("eyes_tilt_rest_deg", &C::eyes_tilt_rest_deg, "Eye tilt at rest [deg]",
         Range{-30.0, 30.0});
  f->Add("eyes_version_rest_deg", &C::eyes_version_rest_deg, "Eye version at rest [deg]",
         Range{-30.0, 30.0});
  f->Add("max_velocity_deg_s", &C::max_velocity_deg_s, "Cap on any head joint's speed [deg/s]",
         Range{0.1, 1000.0});
  f->Add("centred_px", &C::centred_px, "Image error in each eye counted as centred [px]",
         Range{0.01, 100.0});
  f->Add("centred_hold_s", &C::centred_hold_s, "Time centred before it counts [s]",
         Range{0.0, 10.0});
  f->Add("default_range_m", &C::default_range_m,
         "Range assumed for a ball seen by one eye only, before any stereo [m]", Range{0.05, 10.0});
  f->Add("lost_after_s", &C::lost_after_s, "Unseen this long: searching [s]", Range{0.01, 60.0});
  f->Add("average_frames", &C::average_frames,
         "Centred frames averaged into the ball's position (1-32)", Range{1, 32});
  f->Add("sphere_centre", &C::sphere_centre,
         "Use the image of the sphere's centre recovered from the outline, not the ellipse centre");
}
}  // namespace cubreach::config
