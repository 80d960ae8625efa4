#include "control/gaze/eye_head_calibration.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <opencv2/calib3d.hpp>

#include "kinematics/icub.h"
#include "vision/camera_matrix.h"
#include "vision/stereo.h"

namespace cubreach::control {

namespace {

namespace kin = cubreach::kinematics;

constexpr std::array<kin::Side, 2> kEyes{kin::Side::kLeft, kin::Side::kRight};

// The head's encoders with offsets added to the eyes' (tilt, version, vergence).
kin::HeadAngles WithEyeOffsets(const EyeHeadView& view, const std::array<double, 3>& offsets) {
  kin::HeadAngles head = view.head;
  for (std::size_t i = 0; i < 3; ++i) head[3 + i] += offsets[i];
  return head;
}

// The eye's last link (its DH end frame, before the camera's HN) in the root frame.
Eigen::Isometry3d X_RootLink(const kin::IcubKinematics& kinematics, kin::Side eye,
                             const EyeHeadView& view) {
  std::array<double, kin::kEyeChainLinks> q{};
  kin::EyeChainAngles(eye, view.torso, view.head, q);
  const kin::DhChain& chain = kinematics.eye(eye);
  return chain.FramePose(q, chain.num_links()) * chain.HN().inverse();
}

Eigen::Isometry3d FromCv(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) X.linear()(i, j) = R.at<double>(i, j);
    X.translation()(i) = t.at<double>(i);
  }
  return X;
}

void ToCv(const Eigen::Isometry3d& X, cv::Mat* R, cv::Mat* t) {
  *R = cv::Mat(3, 3, CV_64F);
  *t = cv::Mat(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R->at<double>(i, j) = X.linear()(i, j);
    t->at<double>(i) = X.translation()(i);
  }
}

// Parameters of the bundle: the three eye offsets, the board's pose in the root frame, and
// each camera's pose in its eye's last link; each pose as a rotation vector applied to its
// start's rotation, then a translation added to its start's.
constexpr int kOffsets = 0, kBoard = 3, kLeftCamera = 9, kRightCamera = 15, kParameters = 21;
using Parameters = Eigen::Matrix<double, kParameters, 1>;
using Mask = std::array<bool, kParameters>;

Eigen::Isometry3d Perturbed(const Eigen::Isometry3d& start, const Parameters& x, int at) {
  const Eigen::Vector3d w = x.segment<3>(at);
  Eigen::Isometry3d X = start;
  if (w.norm() > 0.0) X.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()) * start.linear();
  X.translation() = start.translation() + x.segment<3>(at + 3);
  return X;
}

Mask Free(std::initializer_list<int> blocks) {
  Mask free{};
  for (const int at : blocks) {
    const int n = at == kOffsets ? 3 : 6;
    for (int k = at; k < at + n; ++k) free[static_cast<std::size_t>(k)] = true;
  }
  return free;
}

struct Bundle {
  const std::vector<EyeHeadView>& views;
  const std::vector<cv::Point3f>& grid;
  const std::array<hal::CameraIntrinsics, 2>& eyes;
  const kin::IcubKinematics& kinematics;
  Eigen::Isometry3d board_start;
  std::array<Eigen::Isometry3d, 2> camera_start;  // X_LinkCamera

  // Every corner's reprojection error, both coordinates, in a fixed order.
  Eigen::VectorXd Residuals(const Parameters& x) const {
    const std::array<double, 3> offsets{x(kOffsets), x(kOffsets + 1), x(kOffsets + 2)};
    const Eigen::Isometry3d X_RootBoard = Perturbed(board_start, x, kBoard);
    const std::array<Eigen::Isometry3d, 2> X_LinkCamera{
        Perturbed(camera_start[0], x, kLeftCamera), Perturbed(camera_start[1], x, kRightCamera)};
    std::vector<double> r;
    for (const EyeHeadView& view : views) {
      EyeHeadView offset = view;
      offset.head = WithEyeOffsets(view, offsets);
      for (std::size_t e = 0; e < 2; ++e) {
        if (view.corners[e].size() != grid.size()) continue;
        const Eigen::Isometry3d X_CameraBoard =
            (X_RootLink(kinematics, kEyes[e], offset) * X_LinkCamera[e]).inverse() * X_RootBoard;
        for (std::size_t c = 0; c < grid.size(); ++c) {
          const Eigen::Vector3d p(grid[c].x, grid[c].y, grid[c].z);
          Eigen::Vector2d uv(1e3, 1e3);  // behind the eye: a large error, not a crash
          vision::ProjectPoint(eyes[e], X_CameraBoard * p, &uv);
          r.push_back(uv.x() - view.corners[e][c].x);
          r.push_back(uv.y() - view.corners[e][c].y);
        }
      }
    }
    return Eigen::Map<Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size()));
  }

  static double Rms(const Eigen::VectorXd& r) {
    return r.size() == 0 ? 0.0 : std::sqrt(r.squaredNorm() / static_cast<double>(r.size()));
  }

  // Levenberg–Marquardt over the parameters `free` selects (numerical Jacobian); the others
  // stay as they are in `x`.
  Parameters Fit(Parameters x, const Mask& free) const {
    double lambda = 1e-3;
    Eigen::VectorXd r = Residuals(x);
    for (int iteration = 0; iteration < 50; ++iteration) {
      Eigen::MatrixXd J = Eigen::MatrixXd::Zero(r.size(), kParameters);
      for (int k = 0; k < kParameters; ++k) {
        if (!free[static_cast<std::size_t>(k)]) continue;
        const double h = 1e-6;
        Parameters plus = x, minus = x;
        plus(k) += h;
        minus(k) -= h;
        J.col(k) = (Residuals(plus) - Residuals(minus)) / (2 * h);
      }
      Eigen::Matrix<double, kParameters, kParameters> A = J.transpose() * J;
      const Parameters g = J.transpose() * r;
      for (int k = 0; k < kParameters; ++k) {
        A(k, k) = free[static_cast<std::size_t>(k)] ? A(k, k) * (1.0 + lambda) + 1e-12 : 1.0;
      }
      const Parameters step = A.ldlt().solve(-g);
      const Eigen::VectorXd r_new = Residuals(x + step);
      if (r_new.squaredNorm() < r.squaredNorm()) {
        x += step;
        const bool settled = r.squaredNorm() - r_new.squaredNorm() < 1e-12 * r.squaredNorm();
        r = r_new;
        lambda = std::max(lambda / 10.0, 1e-9);
        if (settled) break;
      } else {
        lambda *= 10.0;
        if (lambda > 1e9) break;
      }
    }
    return x;
  }
};

}  // namespace

EyeHeadCalibration CalibrateEyeHead(const std::vector<EyeHeadView>& views,
                                    const vision::Chessboard& board,
                                    const std::array<hal::CameraIntrinsics, 2>& eyes,
                                    const kinematics::IcubKinematics& kinematics) {
  const std::vector<cv::Point3f> grid = vision::ChessboardGrid(board);
  std::vector<EyeHeadView> both;
  for (const EyeHeadView& v : views) {
    if (v.corners[0].size() == grid.size() && v.corners[1].size() == grid.size()) both.push_back(v);
  }
  if (both.size() < 3) {
    throw std::invalid_argument(fmt::format(
        "{} head posture{} with the whole board in both eyes; eye-head calibration needs at least "
        "3 (ten or more, the neck and the eyes both turned)",
        both.size(), both.size() == 1 ? "" : "s"));
  }
  EyeHeadCalibration out;
  out.views = static_cast<int>(both.size());
  try {
    for (std::size_t e = 0; e < 2; ++e) {
      const cv::Mat K = vision::CameraMatrix(eyes[e]);
      const cv::Mat D = vision::DistortionVector(eyes[e]);
      std::vector<cv::Mat> R_link, t_link, R_board, t_board;
      for (const EyeHeadView& v : both) {
        cv::Mat rvec, tvec, R, t;
        cv::solvePnP(grid, v.corners[e], K, D, rvec, tvec);
        cv::Rodrigues(rvec, R);
        R_board.push_back(R);
        t_board.push_back(tvec);
        ToCv(X_RootLink(kinematics, kEyes[e], v), &R, &t);
        R_link.push_back(R);
        t_link.push_back(t);
      }
      cv::Mat R, t;
      cv::calibrateHandEye(R_link, t_link, R_board, t_board, R, t, cv::CALIB_HAND_EYE_PARK);
      out.X_LinkCamera_hand_eye[e] = FromCv(R, t);
      out.X_LinkCamera_kinematics[e] = kinematics.eye(kEyes[e]).HN();
    }
  } catch (const cv::Exception& e) {
    throw std::invalid_argument(fmt::format("OpenCV could not calibrate: {}", e.err));
  }

  // The board's pose in the root frame from the first view's left eye, then two bundles
  // (a camera's rotation about its pan axis and that eye's zero are one and the same to the
  // images, so each is fitted with the other held):
  //  - the cameras' mounting, starting from the hand–eye estimate, with the encoders as read;
  //  - the eyes' zeros, with the cameras where the kinematics put them.
  cv::Mat rvec, tvec, R;
  cv::solvePnP(grid, both.front().corners[0], vision::CameraMatrix(eyes[0]),
               vision::DistortionVector(eyes[0]), rvec, tvec);
  cv::Rodrigues(rvec, R);
  const Eigen::Isometry3d board_start =
      kinematics.X_RootCamera(kin::Side::kLeft, both.front().torso, both.front().head) *
      FromCv(R, tvec);
  const Bundle mounting{both, grid, eyes, kinematics, board_start, out.X_LinkCamera_hand_eye};
  const Parameters fitted =
      mounting.Fit(Parameters::Zero(), Free({kBoard, kLeftCamera, kRightCamera}));
  out.rms_mounting_px = Bundle::Rms(mounting.Residuals(fitted));
  out.X_LinkCamera = {Perturbed(mounting.camera_start[0], fitted, kLeftCamera),
                      Perturbed(mounting.camera_start[1], fitted, kRightCamera)};
  for (std::size_t e = 0; e < 2; ++e) {
    const Eigen::Isometry3d d = out.X_LinkCamera_kinematics[e].inverse() * out.X_LinkCamera[e];
    out.camera_rotation_error_deg[e] =
        Eigen::AngleAxisd(d.linear()).angle() * 180.0 / std::numbers::pi;
    out.camera_offset_m[e] = d.translation().norm();
  }

  const Bundle zeros{both, grid, eyes, kinematics, board_start, out.X_LinkCamera_kinematics};
  const Parameters board_only = zeros.Fit(Parameters::Zero(), Free({kBoard}));
  out.rms_as_read_px = Bundle::Rms(zeros.Residuals(board_only));
  const Parameters x = zeros.Fit(board_only, Free({kOffsets, kBoard}));
  out.rms_with_offsets_px = Bundle::Rms(zeros.Residuals(x));
  out.eye_zero_offsets_rad = {x(kOffsets), x(kOffsets + 1), x(kOffsets + 2)};
  out.X_RootBoard = Perturbed(board_start, x, kBoard);
  return out;
}

}  // namespace cubreach::control
