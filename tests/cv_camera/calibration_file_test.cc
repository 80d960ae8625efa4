// Camera calibrations loaded from and saved to OpenCV FileStorage YAML, as OpenCV's calibration
// programs write them (drivers/cv_camera/calibration_file.h).

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/core/persistence.hpp>

#include "drivers/cv_camera/calibration_file.h"
#include "tests/support/build_paths.h"
#include "vision/stereo.h"

namespace cubreach::cv_camera {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(CUBREACH_SOURCE_DIR) / "tests" / "data" / "vision";

class TempDir {
 public:
  TempDir()
      : path_(fs::temp_directory_path() / fmt::format("cubreach-calibration-file-{}", ::getpid())) {
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

TEST(Calibration, ReadsOpenCvCalibrationSampleOutput) {
  // Written by OpenCV's samples/cpp/calibration.cpp (camera_calibration tutorial format).
  const hal::CameraIntrinsics k = LoadCameraIntrinsics(kData / "camera.yml");
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_NEAR(k.fx, 5.3590117051349637e+02, 1e-9);
  EXPECT_NEAR(k.fy, 5.3590117051349637e+02, 1e-9);
  EXPECT_NEAR(k.cx, 3.4227429926016583e+02, 1e-9);
  EXPECT_NEAR(k.cy, 2.3557560607943688e+02, 1e-9);
  EXPECT_NEAR(k.distortion[0], -2.6643160504407053e-01, 1e-12);
  EXPECT_NEAR(k.distortion[4], 1.4286342334385466e-01, 1e-12);
}

TEST(Calibration, ReadsOpenCvStereoCalibrationOutput) {
  // Written by OpenCV's samples/cpp/stereo_calib.cpp.
  const hal::CameraIntrinsics left =
      LoadCameraIntrinsics(kData / "intrinsics.yml", hal::Eye::kLeft, {{320, 240}});
  const hal::CameraIntrinsics right =
      LoadCameraIntrinsics(kData / "intrinsics.yml", hal::Eye::kRight, {{320, 240}});
  EXPECT_EQ(left.width, 320);
  EXPECT_NEAR(left.fx, 257.34, 1e-9);
  EXPECT_NEAR(right.fx, 258.1, 1e-9);
  EXPECT_NEAR(right.distortion[1], 0.021, 1e-12);
  const Eigen::Isometry3d X_RightLeft = LoadStereoExtrinsics(kData / "extrinsics.yml");
  EXPECT_NEAR(X_RightLeft.translation().x(), -0.068, 1e-12);
  EXPECT_NEAR(
      (X_RightLeft.linear().transpose() * X_RightLeft.linear() - Eigen::Matrix3d::Identity())
          .norm(),
      0.0, 1e-9);
  // The loaded rig triangulates what it projects.
  const Eigen::Isometry3d X_WorldLeft = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d X_WorldRight = X_RightLeft.inverse();
  const Eigen::Vector3d p(0.05, -0.02, 0.5);
  Eigen::Vector2d l, r;
  ASSERT_TRUE(vision::ProjectPoint(left, p, &l));
  ASSERT_TRUE(vision::ProjectPoint(right, X_RightLeft * p, &r));
  const vision::Triangulation t = vision::Triangulate(left, X_WorldLeft, l, right, X_WorldRight, r);
  ASSERT_TRUE(t.ok());
  EXPECT_LT((t.p_World - p).norm(), 1e-9);
}

TEST(Calibration, RoundTripsThroughOpenCvFileStorage) {
  TempDir dir;
  hal::CameraIntrinsics k;
  k.width = 800, k.height = 600, k.fx = 700.5, k.fy = 701.25, k.cx = 399.5, k.cy = 301.0;
  k.distortion = {0.1, -0.2, 0.001, 0.002, 0.05};
  SaveCameraIntrinsics(dir / "k.yml", k);
  const hal::CameraIntrinsics back = LoadCameraIntrinsics(dir / "k.yml");
  EXPECT_EQ(back.width, 800);
  EXPECT_EQ(back.fy, 701.25);
  EXPECT_EQ(back.distortion, k.distortion);
  // OpenCV itself reads what we wrote.
  cv::FileStorage fs((dir / "k.yml").string(), cv::FileStorage::READ);
  cv::Mat m;
  fs["camera_matrix"] >> m;
  EXPECT_EQ(m.at<double>(0, 2), 399.5);
}

TEST(Calibration, BadFilesNameTheFileAndKey) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  auto error = [](auto&& f) {
    try {
      f();
    } catch (const CalibrationError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string header = "%YAML:1.0\n---\n";
  const std::string matrix =
      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
      "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n";
  EXPECT_NE(error([&] { LoadCameraIntrinsics(dir / "missing.yml"); }).find("no such file"),
            std::string::npos);
  const auto no_dist = write("nodist.yml", header + matrix);
  EXPECT_NE(error([&] { LoadCameraIntrinsics(no_dist); }).find("distortion_coefficients"),
            std::string::npos);
  const auto no_k = write("nok.yml", header + "image_width: 3\n");
  const std::string e = error([&] { LoadCameraIntrinsics(no_k); });
  EXPECT_NE(e.find("nok.yml"), std::string::npos);
  EXPECT_NE(e.find("camera_matrix"), std::string::npos);
  const auto shape =
      write("shape.yml", header +
                             "camera_matrix: !!opencv-matrix\n   rows: 2\n   cols: 3\n"
                             "   dt: d\n   data: [ 1., 0., 3., 0., 1., 4. ]\n");
  EXPECT_NE(error([&] { LoadCameraIntrinsics(shape); }).find("3×3"), std::string::npos);
  const auto rational = write(
      "rational.yml", header + matrix +
                          "distortion_coefficients: !!opencv-matrix\n   rows: 8\n"
                          "   cols: 1\n   dt: d\n   data: [ 0., 0., 0., 0., 0., 0.1, 0., 0. ]\n");
  EXPECT_NE(error([&] { LoadCameraIntrinsics(rational); }).find("5-coefficient"),
            std::string::npos);
  const auto broken = write("broken.yml", header + "camera_matrix: [ 1, 2\n  oops: {\n");
  const std::string b = error([&] { LoadCameraIntrinsics(broken); });
  EXPECT_NE(b.find("broken.yml"), std::string::npos) << b;
  const auto not_rotation =
      write("r.yml", header +
                         "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                         "   data: [ 2., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
                         "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n"
                         "   data: [ 0.068, 0., 0. ]\n");
  EXPECT_NE(error([&] { LoadStereoExtrinsics(not_rotation); }).find("not a rotation"),
            std::string::npos);
}

}  // namespace
}  // namespace cubreach::cv_camera
