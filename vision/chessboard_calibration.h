#pragma once

/// @file
/// Stereo camera calibration from a chessboard, as OpenCV does it: the board's inner corners
/// found in both eyes (`cv::findChessboardCorners`, refined by `cv::cornerSubPix`), each eye
/// calibrated (`cv::calibrateCamera`), then the pair (`cv::stereoCalibrate`, the intrinsics
/// refined with it). With it: which parts of each image the kept views cover, so that a user
/// holding the board knows where to move it next.
///
/// Not real-time: it allocates and takes milliseconds a view; `cubreach camera calibrate`
/// runs it.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hal/stereo_camera.h"

namespace cubreach::vision {

/// A printed chessboard: OpenCV's pattern size (the inner corners, where four squares meet)
/// and the side of a square, which sets the units of the extrinsics (metres here).
struct Chessboard {
  int inner_columns{9};  ///< corners along a row
  int inner_rows{6};     ///< corners along a column
  double square_m{0.025};
};

/// The inner corners in the board's own frame, in FindChessboard's order: row by row, (c·s,
/// r·s, 0) [m] for column c and row r.
std::vector<cv::Point3f> ChessboardGrid(const Chessboard& board);

/// The board's inner corners in `bgr` (or grey), row by row, refined to sub-pixel; empty when
/// the whole board is not found. A board seen the other way round (turned 180° in its plane)
/// is listed from the same image corner, so that both eyes of a pair list the same corners in
/// the same order: the first corner is the one nearer the image's top left.
std::vector<cv::Point2f> FindChessboard(const cv::Mat& bgr, const Chessboard& board);

/// Which cells of a grid over the image hold at least one corner of a kept view.
class ImageCoverage {
 public:
  static constexpr int kColumns = 4;
  static constexpr int kRows = 3;

  explicit ImageCoverage(cv::Size image = {320, 240});
  void Add(const std::vector<cv::Point2f>& corners);
  int covered() const;
  static constexpr int cells() { return kColumns * kRows; }
  /// The cells still without a corner, named ("top left", "middle right", ...); empty when
  /// every cell is covered.
  std::vector<std::string> Missing() const;
  /// The grid as rows of '#' (covered) and '.', top row first, separated by '/'.
  std::string Map() const;

 private:
  cv::Size image_;
  std::array<int, kColumns * kRows> corners_{};
};

/// A calibrated stereo pair. Reprojection errors are root mean squares over every corner of
/// every kept view [px].
struct StereoCalibrationResult {
  hal::CameraIntrinsics left;
  hal::CameraIntrinsics right;
  /// The right camera from the left one: p_Right = X_RightLeft · p_Left (OpenCV's R, T), in
  /// the units of Chessboard::square_m. |translation| is the baseline.
  Eigen::Isometry3d X_RightLeft{Eigen::Isometry3d::Identity()};
  double rms_px{0.0};        ///< of the pair, cv::stereoCalibrate's
  double left_rms_px{0.0};   ///< of the left eye calibrated alone
  double right_rms_px{0.0};  ///< of the right eye calibrated alone
  int views{0};
};

/// Collects views of a chessboard seen by both eyes and calibrates the pair from them.
class StereoCalibrator {
 public:
  /// Fewer views than this cannot calibrate (OpenCV needs several board poses; ten or more
  /// spread over the image give good intrinsics).
  static constexpr int kMinViews = 4;

  enum class Verdict {
    kKept,         ///< both eyes saw the whole board, and it moved since the last kept view
    kNotInLeft,    ///< the left eye did not see the whole board
    kNotInRight,   ///< the right eye did not
    kNotInEither,  ///< neither did
    kNotMoved,     ///< seen, but too close to the last kept view to add anything
    kWrongSize,    ///< an image of another size than the calibrator's
  };

  /// `min_motion_px`: a view is kept only when the board's corners moved at least this much
  /// (mean, in the left eye) since the last kept view: a board held still for a second at
  /// 30 Hz is one view, not thirty.
  StereoCalibrator(const Chessboard& board, cv::Size image_size, double min_motion_px = 8.0);

  /// Looks for the board in both images and keeps the view when it is worth keeping.
  Verdict Add(const cv::Mat& left, const cv::Mat& right);

  int views() const { return static_cast<int>(left_corners_.size()); }
  const ImageCoverage& coverage(hal::Eye eye) const {
    return eye == hal::Eye::kLeft ? left_coverage_ : right_coverage_;
  }
  const Chessboard& board() const { return board_; }
  cv::Size image_size() const { return size_; }

  /// Calibrates each eye (5-coefficient distortion with k3 fixed at 0) and then the pair.
  /// std::runtime_error with fewer than kMinViews views, or when OpenCV fails.
  StereoCalibrationResult Calibrate() const;

 private:
  Chessboard board_;
  cv::Size size_;
  double min_motion_px_;
  std::vector<std::vector<cv::Point2f>> left_corners_, right_corners_;
  ImageCoverage left_coverage_, right_coverage_;
};

const char* ToString(StereoCalibrator::Verdict verdict);

}  // namespace cubreach::vision
