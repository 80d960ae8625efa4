#include "vision/chessboard_calibration.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace cubreach::vision {

namespace {

cv::Mat Grey(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return grey;
}

// The smallest distance between neighbours along the board's rows [px].
double SmallestSpacing(const std::vector<cv::Point2f>& corners, const Chessboard& board) {
  double smallest = 1e9;
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c + 1 < board.inner_columns; ++c) {
      const cv::Point2f d = corners[static_cast<std::size_t>(r * board.inner_columns + c + 1)] -
                            corners[static_cast<std::size_t>(r * board.inner_columns + c)];
      smallest = std::min(smallest, std::hypot(static_cast<double>(d.x), static_cast<double>(d.y)));
    }
  }
  return smallest;
}

// The direction from the first corner to the last.
cv::Point2f Diagonal(const std::vector<cv::Point2f>& corners) {
  return corners.back() - corners.front();
}

double MeanDistance(const std::vector<cv::Point2f>& a, const std::vector<cv::Point2f>& b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sum += std::hypot(static_cast<double>(a[i].x - b[i].x), static_cast<double>(a[i].y - b[i].y));
  }
  return a.empty() ? 0.0 : sum / static_cast<double>(a.size());
}

hal::CameraIntrinsics Intrinsics(const cv::Mat& K, const cv::Mat& D, cv::Size size) {
  hal::CameraIntrinsics k;
  k.width = size.width;
  k.height = size.height;
  k.fx = K.at<double>(0, 0);
  k.fy = K.at<double>(1, 1);
  k.cx = K.at<double>(0, 2);
  k.cy = K.at<double>(1, 2);
  for (int i = 0; i < 5; ++i) {
    k.distortion[static_cast<std::size_t>(i)] =
        i < static_cast<int>(D.total()) ? D.at<double>(i) : 0.0;
  }
  return k;
}

}  // namespace

std::vector<cv::Point3f> ChessboardGrid(const Chessboard& board) {
  std::vector<cv::Point3f> grid;
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c < board.inner_columns; ++c) {
      grid.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m),
                        0.0f);
    }
  }
  return grid;
}

std::vector<cv::Point2f> FindChessboard(const cv::Mat& bgr, const Chessboard& board) {
  const cv::Mat grey = Grey(bgr);
  const cv::Size pattern(board.inner_columns, board.inner_rows);
  std::vector<cv::Point2f> corners;
  const bool found = cv::findChessboardCorners(
      grey, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!found || corners.size() != static_cast<std::size_t>(pattern.area())) return {};
  // The refinement's window must not reach the next corner: under half a square.
  const int half_window =
      std::clamp(static_cast<int>(SmallestSpacing(corners, board) / 2.0) - 1, 1, 7);
  cv::cornerSubPix(grey, corners, cv::Size(half_window, half_window), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-3));
  // The board turned 180° in its plane looks the same and OpenCV may list it from either end.
  const cv::Point2f d = Diagonal(corners);
  if (d.x + d.y < 0.0f) std::reverse(corners.begin(), corners.end());
  return corners;
}

// ----- ImageCoverage -----

ImageCoverage::ImageCoverage(cv::Size image) : image_(image) {}

void ImageCoverage::Add(const std::vector<cv::Point2f>& corners) {
  for (const cv::Point2f& p : corners) {
    const int c = std::clamp(static_cast<int>(p.x * kColumns / static_cast<float>(image_.width)), 0,
                             kColumns - 1);
    const int r =
        std::clamp(static_cast<int>(p.y * kRows / static_cast<float>(image_.height)), 0, kRows - 1);
    ++corners_[static_cast<std::size_t>(r * kColumns + c)];
  }
}

int ImageCoverage::covered() const {
  return static_cast<int>(
      std::count_if(corners_.begin(), corners_.end(), [](int n) { return n > 0; }));
}

std::vector<std::string> ImageCoverage::Missing() const {
  static constexpr std::array<const char*, kRows> kRowNames{"top", "middle", "bottom"};
  static constexpr std::array<const char*, kColumns> kColumnNames{"left", "centre-left",
                                                                  "centre-right", "right"};
  std::vector<std::string> missing;
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < kColumns; ++c) {
      if (corners_[static_cast<std::size_t>(r * kColumns + c)] == 0) {
        missing.push_back(fmt::format("{} {}", kRowNames[static_cast<std::size_t>(r)],
                                      kColumnNames[static_cast<std::size_t>(c)]));
      }
    }
  }
  return missing;
}

std::string ImageCoverage::Map() const {
  std::string map;
  for (int r = 0; r < kRows; ++r) {
    if (r > 0) map += '/';
    for (int c = 0; c < kColumns; ++c) {
      map += corners_[static_cast<std::size_t>(r * kColumns + c)] > 0 ? '#' : '.';
    }
  }
  return map;
}

// ----- StereoCalibrator -----

StereoCalibrator::StereoCalibrator(const Chessboard& board, cv::Size image_size,
                                   double min_motion_px)
    : board_(board),
      size_(image_size),
      min_motion_px_(min_motion_px),
      left_coverage_(image_size),
      right_coverage_(image_size) {
  if (board.inner_columns < 2 || board.inner_rows < 2 || !(board.square_m > 0.0)) {
    throw std::invalid_argument(fmt::format(
        "a chessboard needs at least 2 × 2 inner corners and a positive square, got {} × {}, {} m",
        board.inner_columns, board.inner_rows, board.square_m));
  }
}

StereoCalibrator::Verdict StereoCalibrator::Add(const cv::Mat& left, const cv::Mat& right) {
  if (left.size() != size_ || right.size() != size_) return Verdict::kWrongSize;
  std::vector<cv::Point2f> l = FindChessboard(left, board_);
  std::vector<cv::Point2f> r = FindChessboard(right, board_);
  if (l.empty() && r.empty()) return Verdict::kNotInEither;
  if (l.empty()) return Verdict::kNotInLeft;
  if (r.empty()) return Verdict::kNotInRight;
  // Both eyes list the corners from the same end (they see the board nearly alike).
  const cv::Point2f dl = Diagonal(l), dr = Diagonal(r);
  if (dl.dot(dr) < 0.0f) std::reverse(r.begin(), r.end());
  if (!left_corners_.empty() && MeanDistance(l, left_corners_.back()) < min_motion_px_) {
    return Verdict::kNotMoved;
  }
  left_coverage_.Add(l);
  right_coverage_.Add(r);
  left_corners_.push_back(std::move(l));
  right_corners_.push_back(std::move(r));
  return Verdict::kKept;
}

StereoCalibrationResult StereoCalibrator::Calibrate() const {
  if (views() < kMinViews) {
    throw std::runtime_error(fmt::format(
        "{} view{} of the board in both eyes; calibrating needs at least {} (ten or more, "
        "spread over the image, tilted, near and far, give good intrinsics)",
        views(), views() == 1 ? "" : "s", kMinViews));
  }
  const std::vector<std::vector<cv::Point3f>> objects(left_corners_.size(), ChessboardGrid(board_));
  StereoCalibrationResult out;
  out.views = views();
  try {
    const int flags = cv::CALIB_FIX_K3;
    cv::Mat K1, D1, K2, D2, rvecs, tvecs;
    out.left_rms_px =
        cv::calibrateCamera(objects, left_corners_, size_, K1, D1, rvecs, tvecs, flags);
    out.right_rms_px =
        cv::calibrateCamera(objects, right_corners_, size_, K2, D2, rvecs, tvecs, flags);
    cv::Mat R, T, E, F;
    out.rms_px = cv::stereoCalibrate(
        objects, left_corners_, right_corners_, K1, D1, K2, D2, size_, R, T, E, F,
        cv::CALIB_USE_INTRINSIC_GUESS | flags,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-9));
    out.left = Intrinsics(K1, D1, size_);
    out.right = Intrinsics(K2, D2, size_);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) out.X_RightLeft.linear()(i, j) = R.at<double>(i, j);
      out.X_RightLeft.translation()(i) = T.at<double>(i);
    }
  } catch (const cv::Exception& e) {
    throw std::runtime_error(
        fmt::format("OpenCV could not calibrate from {} views: {}", views(), e.err));
  }
  return out;
}

const char* ToString(StereoCalibrator::Verdict verdict) {
  switch (verdict) {
    case StereoCalibrator::Verdict::kKept:
      return "kept";
    case StereoCalibrator::Verdict::kNotInLeft:
      return "not in the left eye";
    case StereoCalibrator::Verdict::kNotInRight:
      return "not in the right eye";
    case StereoCalibrator::Verdict::kNotInEither:
      return "not in either eye";
    case StereoCalibrator::Verdict::kNotMoved:
      return "not moved since the last view";
    case StereoCalibrator::Verdict::kWrongSize:
      return "images of another size";
  }
  return "?";
}

}  // namespace cubreach::vision
