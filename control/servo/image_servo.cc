#include "control/servo/image_servo.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace cubreach::control {

namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
using JointMatrix = Eigen::Matrix<double, kNumModelJoints, kNumModelJoints>;

// Rows of J with weight w (zero weight: the row is dropped, even when it is NaN) and the
// weighted error; columns of frozen joints removed.
void Weighted(const ServoTarget& t, const FeatureVector& w, const FeatureVector& s,
              const FeatureJacobian& jacobian, std::uint32_t frozen, FeatureJacobian* J,
              FeatureJacobian* WJ, FeatureVector* We) {
  for (int i = 0; i < kNumFeatures; ++i) {
    if (w(i) > 0.0) {
      J->row(i) = jacobian.row(i);
      (*We)(i) = w(i) * (t.features(i) - s(i));
    } else {
      J->row(i).setZero();
      (*We)(i) = 0.0;
    }
  }
  // Stereo points: the error and the rows as a 3D point's motion can change them (the
  // projector is symmetric, so JᵀWe and JᵀWJ are those of the projected problem).
  for (int m = 0; m < kNumMarkers; ++m) {
    const int i = FeatureIndex(m, 0);
    if (((t.stereo_points >> m) & 1u) == 0 || !(w.segment<4>(i).minCoeff() > 0.0)) continue;
    const Eigen::Matrix4d& P = t.stereo_projector[static_cast<std::size_t>(m)];
    J->middleRows<4>(i) = (P * J->middleRows<4>(i)).eval();
    We->segment<4>(i) = (P * We->segment<4>(i)).eval();
  }
  for (int j = 0; j < kNumModelJoints; ++j) {
    if ((frozen >> j) & 1u) J->col(j).setZero();
  }
  *WJ = w.asDiagonal() * (*J);
}

// H with the frozen joints' rows and columns replaced by the identity's, so that their dq is 0.
void Freeze(std::uint32_t frozen, JointMatrix* H) {
  for (int j = 0; j < kNumModelJoints; ++j) {
    if ((frozen >> j) & 1u) {
      H->row(j).setZero();
      H->col(j).setZero();
      (*H)(j, j) = 1.0;
    }
  }
}

// dq = (JᵀWJ + λ²I)⁻¹ JᵀW e for the primary features; then the secondary features' damped
// least-squares step inside the primary task's null space N (the eigenvectors of JᵀWJ with
// negligible eigenvalues), so that the secondary task cannot disturb the primary one.
JointVector Solve(const ServoTarget& t, const FeatureVector& s, const FeatureJacobian& jacobian,
                  double lambda2, std::uint32_t frozen) {
  const FeatureVector& w1 = t.weights;
  const FeatureVector& w2 = t.secondary;
  FeatureJacobian J, WJ;
  FeatureVector We;
  Weighted(t, w1, s, jacobian, frozen, &J, &WJ, &We);
  const JointMatrix G = WJ.transpose() * J;  // JᵀWJ
  JointMatrix H = G + lambda2 * JointMatrix::Identity();
  Freeze(frozen, &H);
  const JointVector dq = H.ldlt().solve(J.transpose() * We);
  if (!(w2.maxCoeff() > 0.0)) return dq;
  const Eigen::SelfAdjointEigenSolver<JointMatrix> eig(G);
  if (eig.info() != Eigen::Success) return dq;
  const double largest = eig.eigenvalues().maxCoeff();
  JointMatrix N = JointMatrix::Zero();
  for (int k = 0; k < kNumModelJoints; ++k) {
    if (eig.eigenvalues()(k) <= 1e-6 * largest) {
      N += eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose();
    }
  }
  for (int j = 0; j < kNumModelJoints; ++j) {
    if ((frozen >> j) & 1u) {
      N.row(j).setZero();
      N.col(j).setZero();
    }
  }
  FeatureJacobian J2, WJ2;
  FeatureVector We2;
  Weighted(t, w2, s, jacobian, frozen, &J2, &WJ2, &We2);
  // The secondary error left after the primary step.
  We2 -= WJ2 * dq;
  const FeatureJacobian J2N = J2 * N;
  const FeatureJacobian WJ2N = WJ2 * N;
  JointMatrix H2 = WJ2N.transpose() * J2N + lambda2 * JointMatrix::Identity();
  Freeze(frozen, &H2);
  const JointVector dq2 = H2.ldlt().solve(J2N.transpose() * We2);
  return dq + N * dq2;
}
}  // namespace

const char* ToString(ServoStatus status) {
  switch (status) {
    case ServoStatus::kIdle:
      return "idle";
    case ServoStatus::kRunning:
      return "running";
    case ServoStatus::kConverged:
      return "converged";
    case ServoStatus::kNoProgress:
      return "no-progress";
    case ServoStatus::kOutOfReach:
      return "out-of-reach";
    case ServoStatus::kTimeout:
      return "timeout";
    case ServoStatus::kFault:
      return "fault";
  }
  return "?";
}

ServoTarget ServoTarget::Point(int marker, const Eigen::Vector4d& uv) {
  ServoTarget t;
  t.features.segment<4>(FeatureIndex(marker, 0)) = uv;
  t.weights.segment<4>(FeatureIndex(marker, 0)).setOnes();
  return t;
}

ServoTarget ServoTarget::Pose(const FeatureVector& features) {
  ServoTarget t;
  t.features = features;
  t.weights.setOnes();
  return t;
}

void ImageServo::Configure(const ServoConfig& config, const JointVector& min_position,
                           const JointVector& max_position) {
  if (!((max_position - min_position).minCoeff() > 0.0)) {
    throw std::invalid_argument("servo: joint box is empty or inverted");
  }
  Validate(config);
  config_ = config;
  lo_ = min_position;
  hi_ = max_position;
  status_ = ServoStatus::kIdle;
}

void ImageServo::Validate(const ServoConfig& config) {
  if (!(config.gain_start_per_s > 0.0) || !(config.gain_end_per_s > 0.0) ||
      !(config.gain_ramp_s >= 0.0) || !(config.damping_px >= 0.0) ||
      !(config.max_velocity_deg_s > 0.0) || !(config.converged_px > 0.0) ||
      !(config.progress_window_s > 0.0) || !(config.timeout_s > 0.0)) {
    throw std::invalid_argument("servo: gains, speeds, tolerances and times must be positive");
  }
}

void ImageServo::Retune(const ServoConfig& config) {
  config_ = config;
}

void ImageServo::Errors(const ServoTarget& target, const FeatureVector& features, double* max_px,
                        double* rms_px) {
  double max2 = 0.0, sum2 = 0.0, weight = 0.0;
  for (int m = 0; m < kNumMarkers; ++m) {
    // A stereo point's error as a 3D point's motion can remove it (what the law servoes).
    const int first = FeatureIndex(m, 0);
    Eigen::Vector4d e = features.segment<4>(first) - target.features.segment<4>(first);
    if ((target.stereo_points >> m) & 1u) {
      e = (target.stereo_projector[static_cast<std::size_t>(m)] * e).eval();
    }
    for (int eye = 0; eye < 2; ++eye) {
      const int i = FeatureIndex(m, 2 * eye);
      const double wu = target.weights(i), wv = target.weights(i + 1);
      if (wu <= 0.0 && wv <= 0.0) continue;
      const double du = wu > 0.0 ? e(2 * eye) : 0.0;
      const double dv = wv > 0.0 ? e(2 * eye + 1) : 0.0;
      max2 = std::max(max2, du * du + dv * dv);
      sum2 += wu * du * du + wv * dv * dv;
      weight += wu + wv;
    }
  }
  *max_px = std::sqrt(max2);
  *rms_px = weight > 0.0 ? std::sqrt(sum2 / weight) : 0.0;
}

void ImageServo::Start(const ServoTarget& target) {
  target_ = target;
  status_ = ServoStatus::kRunning;
  elapsed_s_ = 0.0;
  steps_ = 0;
  converged_steps_ = -1;
  converged_s_ = -1.0;
  below_s_ = 0.0;
  window_start_s_ = 0.0;
  window_start_error_ = -1.0;
  window_limited_ = false;
  limited_ = 0;
  last_step_.setZero();
}

void ImageServo::UpdateTarget(const ServoTarget& target) {
  target_ = target;
  if (status_ == ServoStatus::kIdle) return;
  if (Finished(status_)) {
    status_ = ServoStatus::kRunning;
    below_s_ = 0.0;
    window_start_s_ = elapsed_s_;
    window_start_error_ = -1.0;
    window_limited_ = false;
  }
}

ServoStatus ImageServo::Step(const ServoInput& in, JointVector* q_next) {
  *q_next = in.q_command;
  if (status_ == ServoStatus::kIdle) return status_;
  if (Finished(status_) && status_ != ServoStatus::kConverged) return status_;
  if (!in.q_command.allFinite() || !std::isfinite(in.dt_s) || in.dt_s < 0.0) {
    status_ = ServoStatus::kFault;
    return status_;
  }
  // Only the controlled features must be known.
  for (int i = 0; i < kNumFeatures; ++i) {
    if ((target_.weights(i) > 0.0 || target_.secondary(i) > 0.0) &&
        (!std::isfinite(in.features(i)) || !in.jacobian.row(i).allFinite())) {
      status_ = ServoStatus::kFault;
      return status_;
    }
  }
  elapsed_s_ += in.dt_s;
  ++steps_;
  Errors(target_, in.features, &max_error_px_, &rms_error_px_);

  // --- the law: dq = (JᵀWJ + λ²I)⁻¹ JᵀW e, with joints at their limits taken out, and the
  // secondary features in what the primary ones leave free.
  const double margin = config_.limit_margin_deg * kDegToRad;
  const double lambda2 = config_.damping_px * config_.damping_px;
  std::uint32_t frozen = 0;
  JointVector dq = JointVector::Zero();
  for (int iteration = 0; iteration <= kNumModelJoints; ++iteration) {
    dq = Solve(target_, in.features, in.jacobian, lambda2, frozen);
    std::uint32_t more = 0;
    for (int j = 0; j < kNumModelJoints; ++j) {
      if ((frozen >> j) & 1u) continue;
      const bool at_hi = in.q_command(j) >= hi_(j) - margin && dq(j) > 0.0;
      const bool at_lo = in.q_command(j) <= lo_(j) + margin && dq(j) < 0.0;
      if (at_hi || at_lo) more |= 1u << j;
    }
    if (more == 0) break;
    frozen |= more;
  }
  limited_ = frozen;

  // --- α(t): the scheduled gain, then the speed clamp.
  const double ramp =
      config_.gain_ramp_s > 0.0 ? std::min(1.0, elapsed_s_ / config_.gain_ramp_s) : 1.0;
  const double gain =
      config_.gain_start_per_s + ramp * (config_.gain_end_per_s - config_.gain_start_per_s);
  last_step_ = gain * dq;
  JointVector step = in.dt_s * last_step_;
  const double max_step = config_.max_velocity_deg_s * kDegToRad * in.dt_s;
  const double largest = step.cwiseAbs().maxCoeff();
  if (largest > max_step && largest > 0.0) step *= max_step / largest;
  const JointVector next = (in.q_command + step).cwiseMax(lo_).cwiseMin(hi_);
  if (!next.allFinite()) {
    status_ = ServoStatus::kFault;
    return status_;
  }
  *q_next = next;

  // --- convergence and failure.
  if (max_error_px_ < config_.converged_px) {
    below_s_ += in.dt_s;
    if (below_s_ + 1e-12 >= config_.converged_hold_s && status_ == ServoStatus::kRunning) {
      status_ = ServoStatus::kConverged;
      if (converged_steps_ < 0) {
        converged_steps_ = steps_;
        converged_s_ = elapsed_s_;
      }
    }
  } else {
    below_s_ = 0.0;
  }
  if (status_ == ServoStatus::kRunning) {
    window_limited_ = window_limited_ || limited_ != 0;
    if (window_start_error_ < 0.0) {
      window_start_error_ = rms_error_px_;
      window_start_s_ = elapsed_s_;
    } else if (elapsed_s_ - window_start_s_ >= config_.progress_window_s) {
      const double wanted = window_start_error_ * (1.0 - config_.progress_min_fraction);
      if (rms_error_px_ > wanted) {
        status_ = window_limited_ ? ServoStatus::kOutOfReach : ServoStatus::kNoProgress;
      }
      window_start_error_ = rms_error_px_;
      window_start_s_ = elapsed_s_;
      window_limited_ = false;
    }
    if (status_ == ServoStatus::kRunning && elapsed_s_ > config_.timeout_s) {
      status_ = ServoStatus::kTimeout;
    }
  }
  return status_;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::ServoConfig>::Describe(Fields<control::ServoConfig>* f) {
  using C = control::ServoConfig;
  f->Add("gain_start_per_s", &C::gain_start_per_s, "alpha(t)/dt right after a start [1/s]",
         Range{1e-3, 1000.0});
  f->Add("gain_end_per_s", &C::gain_end_per_s, "alpha(t)/dt after the ramp [1/s]",
         Range{1e-3, 1000.0});
  f->Add("gain_ramp_s", &C::gain_ramp_s, "Linear ramp of the gain after a start [s]",
         Range{0.0, 60.0});
  f->Add("damping_px", &C::damping_px, "Damping lambda of the least squares [px/rad]",
         Range{0.0, 1e4});
  f->Add("max_velocity_deg_s", &C::max_velocity_deg_s, "Cap on any joint's step speed [deg/s]",
         Range{0.01, 1000.0});
  f->Add("limit_margin_deg", &C::limit_margin_deg,
         "A joint this close to its box edge is not driven further towards it [deg]",
         Range{0.0, 30.0});
  f->Add("converged_px", &C::converged_px, "Largest point error accepted as converged [px]",
         Range{1e-3, 100.0});
  f->Add("converged_hold_s", &C::converged_hold_s, "Time below converged_px to declare it [s]",
         Range{0.0, 10.0});
  f->Add("progress_window_s", &C::progress_window_s,
         "Window over which the error must shrink, else the servo has stalled [s]",
         Range{0.01, 600.0});
  f->Add("progress_min_fraction", &C::progress_min_fraction,
         "Fraction by which the RMS error must shrink per window", Range{0.0, 1.0});
  f->Add("timeout_s", &C::timeout_s, "Give up after this long [s]", Range{0.01, 3600.0});
}
}  // namespace cubreach::config
