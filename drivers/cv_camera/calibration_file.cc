#include "drivers/cv_camera/calibration_file.h"

#include <cmath>
#include <initializer_list>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>

#include "core/atomic_file.h"
#include "vision/camera_matrix.h"

namespace cubreach::cv_camera {

namespace {

[[noreturn]] void Fail(const std::filesystem::path& path, const std::string& message) {
  throw CalibrationError(fmt::format("{}: {}", path.string(), message));
}

cv::FileStorage Open(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) Fail(path, "no such file");
  cv::FileStorage fs;
  try {
    if (!fs.open(path.string(), cv::FileStorage::READ | cv::FileStorage::FORMAT_AUTO)) {
      Fail(path, "cannot open as an OpenCV FileStorage file (YAML, XML or JSON)");
    }
  } catch (const cv::Exception& e) {
    // OpenCV's parser reports "file(line): message" in e.err.
    Fail(path, fmt::format("not a valid OpenCV FileStorage file: {}", e.err));
  }
  return fs;
}

// The first of `keys` present in the file, or an empty node.
cv::FileNode Find(const cv::FileStorage& fs, std::initializer_list<const char*> keys,
                  std::string* found) {
  for (const char* key : keys) {
    cv::FileNode node = fs[key];
    if (!node.empty()) {
      *found = key;
      return node;
    }
  }
  return {};
}

std::string KeyList(std::initializer_list<const char*> keys) {
  std::string out;
  for (const char* key : keys) out += fmt::format("{}'{}'", out.empty() ? "" : " or ", key);
  return out;
}

cv::Mat ReadMatrix(const std::filesystem::path& path, const cv::FileStorage& fs,
                   std::initializer_list<const char*> keys, std::string* key) {
  const cv::FileNode node = Find(fs, keys, key);
  if (node.empty()) Fail(path, fmt::format("missing key {}", KeyList(keys)));
  cv::Mat m;
  try {
    node >> m;
  } catch (const cv::Exception& e) {
    Fail(path, fmt::format("key '{}': not a matrix: {}", *key, e.err));
  }
  if (m.empty()) Fail(path, fmt::format("key '{}': not a matrix (!!opencv-matrix)", *key));
  cv::Mat d;
  m.convertTo(d, CV_64F);
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) {
      if (!std::isfinite(d.at<double>(r, c))) {
        Fail(path, fmt::format("key '{}': element ({}, {}) is not finite", *key, r, c));
      }
    }
  }
  return d;
}

std::optional<int> ReadInt(const cv::FileStorage& fs, const char* key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || !node.isInt()) return std::nullopt;
  return static_cast<int>(node);
}

}  // namespace

hal::CameraIntrinsics LoadCameraIntrinsics(const std::filesystem::path& path, hal::Eye eye,
                                           std::optional<std::pair<int, int>> default_size) {
  cv::FileStorage fs = Open(path);
  const bool left = eye == hal::Eye::kLeft;
  std::string key;
  const cv::Mat k = left ? ReadMatrix(path, fs, {"camera_matrix", "cameraMatrix", "K", "M1"}, &key)
                         : ReadMatrix(path, fs, {"camera_matrix", "cameraMatrix", "K", "M2"}, &key);
  if (k.rows != 3 || k.cols != 3) {
    Fail(path, fmt::format("key '{}': the camera matrix must be 3×3, got {}×{}", key, k.rows, k.cols));
  }
  hal::CameraIntrinsics out;
  out.fx = k.at<double>(0, 0);
  out.fy = k.at<double>(1, 1);
  out.cx = k.at<double>(0, 2);
  out.cy = k.at<double>(1, 2);
  if (!(out.fx > 0.0) || !(out.fy > 0.0)) {
    Fail(path, fmt::format("key '{}': fx and fy must be > 0, got {} and {}", key, out.fx, out.fy));
  }
  if (k.at<double>(0, 1) != 0.0 || k.at<double>(1, 0) != 0.0 || k.at<double>(2, 0) != 0.0 ||
      k.at<double>(2, 1) != 0.0 || k.at<double>(2, 2) != 1.0) {
    Fail(path, fmt::format("key '{}': expected [fx 0 cx; 0 fy cy; 0 0 1] (no skew)", key));
  }
  std::string dkey;
  const cv::Mat d = left ? ReadMatrix(path, fs, {"distortion_coefficients", "distCoeffs", "D", "D1"}, &dkey)
                         : ReadMatrix(path, fs, {"distortion_coefficients", "distCoeffs", "D", "D2"}, &dkey);
  const int n = static_cast<int>(d.total());
  if ((d.rows != 1 && d.cols != 1) || (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
    Fail(path, fmt::format("key '{}': expected 4, 5, 8, 12 or 14 distortion coefficients in a "
                           "row or column, got {}×{}",
                           dkey, d.rows, d.cols));
  }
  const double* v = d.ptr<double>();
  for (int i = 0; i < 5; ++i) out.distortion[static_cast<std::size_t>(i)] = i < n ? v[i] : 0.0;
  for (int i = 5; i < n; ++i) {
    if (v[i] != 0.0) {
      Fail(path, fmt::format("key '{}': coefficient {} is {}; only the 5-coefficient model "
                             "(k1, k2, p1, p2, k3) is supported",
                             dkey, i, v[i]));
    }
  }
  const auto w = ReadInt(fs, "image_width"), h = ReadInt(fs, "image_height");
  if (w && h) {
    out.width = *w;
    out.height = *h;
  } else if (default_size) {
    out.width = default_size->first;
    out.height = default_size->second;
  } else {
    out.width = static_cast<int>(std::lround(2.0 * out.cx + 1.0));
    out.height = static_cast<int>(std::lround(2.0 * out.cy + 1.0));
  }
  if (out.width <= 0 || out.height <= 0) {
    Fail(path, fmt::format("image size {}×{} is not positive", out.width, out.height));
  }
  return out;
}

Eigen::Isometry3d LoadStereoExtrinsics(const std::filesystem::path& path) {
  cv::FileStorage fs = Open(path);
  std::string rkey, tkey;
  cv::Mat r = ReadMatrix(path, fs, {"R"}, &rkey);
  const cv::Mat t = ReadMatrix(path, fs, {"T"}, &tkey);
  Eigen::Matrix3d rot;
  if (r.total() == 3 && (r.rows == 1 || r.cols == 1)) {
    const Eigen::Vector3d w(r.ptr<double>()[0], r.ptr<double>()[1], r.ptr<double>()[2]);
    const double angle = w.norm();
    rot = angle > 0.0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix()
                      : Eigen::Matrix3d::Identity();
  } else if (r.rows == 3 && r.cols == 3) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) rot(i, j) = r.at<double>(i, j);
    }
    const double orth = (rot.transpose() * rot - Eigen::Matrix3d::Identity()).norm();
    if (orth > 1e-6 || std::abs(rot.determinant() - 1.0) > 1e-6) {
      Fail(path, fmt::format("key 'R' is not a rotation (‖RᵀR − I‖ = {:.3g}, det = {:.6f})", orth,
                             rot.determinant()));
    }
  } else {
    Fail(path, fmt::format("key 'R': expected a 3×3 rotation or a 3-vector, got {}×{}", r.rows, r.cols));
  }
  if (t.total() != 3 || (t.rows != 1 && t.cols != 1)) {
    Fail(path, fmt::format("key 'T': expected a 3-vector, got {}×{}", t.rows, t.cols));
  }
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = rot;
  x.translation() = Eigen::Vector3d(t.ptr<double>()[0], t.ptr<double>()[1], t.ptr<double>()[2]);
  return x;
}

namespace {

cv::FileStorage MemoryYaml() {
  return cv::FileStorage(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                     cv::FileStorage::FORMAT_YAML);
}

}  // namespace

void SaveCameraIntrinsics(const std::filesystem::path& path, const hal::CameraIntrinsics& k) {
  cv::FileStorage fs = MemoryYaml();
  fs << "image_width" << k.width << "image_height" << k.height;
  fs << "camera_matrix" << vision::CameraMatrix(k) << "distortion_coefficients"
     << vision::DistortionVector(k);
  files::WriteFileAtomically(path, fs.releaseAndGetString());
}

void SaveStereoCalibration(const std::filesystem::path& path, const hal::CameraIntrinsics& left,
                           const hal::CameraIntrinsics& right,
                           const Eigen::Isometry3d& X_RightLeft, const StereoCalibrationNotes& notes) {
  if (left.width != right.width || left.height != right.height) {
    throw std::invalid_argument(fmt::format("{}: the eyes' images differ in size ({}×{}, {}×{})",
                                            path.string(), left.width, left.height, right.width,
                                            right.height));
  }
  cv::Mat R(3, 3, CV_64F), T(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R.at<double>(i, j) = X_RightLeft.linear()(i, j);
    T.at<double>(i) = X_RightLeft.translation()(i);
  }
  cv::FileStorage fs = MemoryYaml();
  fs << "image_width" << left.width << "image_height" << left.height;
  fs << "M1" << vision::CameraMatrix(left) << "D1" << vision::DistortionVector(left);
  fs << "M2" << vision::CameraMatrix(right) << "D2" << vision::DistortionVector(right);
  fs << "R" << R << "T" << T << "rms_px" << notes.rms_px << "views" << notes.views;
  files::WriteFileAtomically(path, fs.releaseAndGetString());
}

}  // namespace cubreach::cv_camera
