#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <yaml-cpp/yaml.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "drivers/cv_camera/files_stereo_camera.h"
#include "drivers/cv_camera/opencv_stereo_camera.h"
#include "hal/backend_registry.h"
#include "rt/clock.h"
#include "tests/support/temp_dir.h"
#include "drivers/cv_camera/calibration_file.h"

namespace cubreach::cv_camera {
namespace {

namespace fs = std::filesystem;
constexpr std::int64_t kMs = 1'000'000;

// Pair `i`: every left pixel (i, 10, 20), every right pixel (i, 30, 40), so that a grabbed
// pair says which file it came from and that the eyes were not swapped.
cv::Mat Image(int i, int green, cv::Size size = {64, 48}) {
  return cv::Mat(size, CV_8UC3, cv::Scalar(i, green, green + 10));
}

void WritePairs(const fs::path& dir, int first, int count, cv::Size size = {64, 48}) {
  fs::create_directories(dir);
  for (int i = first; i < first + count; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d", i);
    ASSERT_TRUE(
        cv::imwrite((dir / (std::string(name) + "_left.png")).string(), Image(i, 10, size)));
    ASSERT_TRUE(
        cv::imwrite((dir / (std::string(name) + "_right.png")).string(), Image(i, 30, size)));
  }
}

int PairIndex(const hal::StereoFrame& frame) {
  EXPECT_EQ(frame.left.at<cv::Vec3b>(5, 5)[1], 10) << "the left image is not a left one";
  EXPECT_EQ(frame.right.at<cv::Vec3b>(5, 5)[1], 30) << "the right image is not a right one";
  EXPECT_EQ(frame.left.at<cv::Vec3b>(5, 5)[0], frame.right.at<cv::Vec3b>(5, 5)[0])
      << "the eyes of two pairs";
  return frame.left.at<cv::Vec3b>(5, 5)[0];
}

TEST(FilesCamera, ReplaysThePairsInOrderAtItsRateThenSaysTheRecordingEnded) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "files");
  WritePairs(dir, 1, 3);
  FilesCameraOptions options;
  options.dir = dir;
  options.rate_hz = 50.0;
  FilesStereoCamera camera(options);
  EXPECT_EQ(camera.num_pairs(), 3u);
  EXPECT_EQ(camera.intrinsics(hal::Eye::kLeft).width, 64);

  hal::StereoFrame frame;
  const std::int64_t start = rt::MonotonicNanos();
  for (int i = 1; i <= 3; ++i) {
    const std::int64_t before = rt::MonotonicNanos();
    ASSERT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kOk) << camera.last_error();
    EXPECT_EQ(PairIndex(frame), i);
    EXPECT_EQ(frame.sequence, static_cast<std::uint64_t>(i));
    EXPECT_GE(frame.left_capture_ns, before);
    EXPECT_EQ(frame.left_capture_ns, frame.right_capture_ns);
  }
  // Three pairs at 50 Hz: the third is due two periods after the first.
  EXPECT_GE(rt::MonotonicNanos() - start, 40 * kMs - kMs);
  EXPECT_EQ(camera.Grab(&frame, 100 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("ended after 3 pairs"), std::string::npos)
      << camera.last_error();
  EXPECT_EQ(camera.Grab(&frame, 100 * kMs), hal::Status::kFault) << "it stays ended";
}

TEST(FilesCamera, LoopsWhenAskedWithSequencesThatKeepIncreasing) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "loop");
  WritePairs(dir, 7, 2);
  FilesCameraOptions options;
  options.dir = dir;
  options.rate_hz = 500.0;
  options.loop = true;
  FilesStereoCamera camera(options);
  hal::StereoFrame frame;
  int seen[5];
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kOk) << camera.last_error();
    EXPECT_EQ(frame.sequence, static_cast<std::uint64_t>(i + 1));
    seen[i] = PairIndex(frame);
  }
  EXPECT_EQ(seen[0], 7);
  EXPECT_EQ(seen[1], 8);
  EXPECT_EQ(seen[2], 7);
  EXPECT_EQ(seen[4], 7);
}

TEST(FilesCamera, APairNotYetDueIsATimeoutAndComesLater) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "due");
  WritePairs(dir, 1, 2);
  FilesCameraOptions options;
  options.dir = dir;
  options.rate_hz = 2.0;  // one every 500 ms
  FilesStereoCamera camera(options);
  hal::StereoFrame frame;
  ASSERT_EQ(camera.Grab(&frame, 10 * kMs), hal::Status::kOk);  // the first is due at once
  EXPECT_EQ(camera.Grab(&frame, 20 * kMs), hal::Status::kTimeout);
  ASSERT_EQ(camera.Grab(&frame, 2000 * kMs), hal::Status::kOk);
  EXPECT_EQ(PairIndex(frame), 2);
}

TEST(FilesCamera, ABrokenPairIsCountedAndSkippedNamingItsFile) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "broken");
  WritePairs(dir, 1, 3);
  std::ofstream(dir / "000002_left.png") << "not a png";
  WritePairs(dir / "other", 4, 1, {32, 24});  // another size
  fs::rename(dir / "other/000004_left.png", dir / "000004_left.png");
  fs::rename(dir / "other/000004_right.png", dir / "000004_right.png");
  FilesCameraOptions options;
  options.dir = dir;
  options.rate_hz = 500.0;
  FilesStereoCamera camera(options);
  hal::StereoFrame frame;
  ASSERT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kOk);
  EXPECT_EQ(PairIndex(frame), 1);
  EXPECT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("000002_left.png cannot be read as an image"),
            std::string::npos)
      << camera.last_error();
  ASSERT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kOk) << camera.last_error();
  EXPECT_EQ(PairIndex(frame), 3);
  EXPECT_EQ(frame.sequence, 2u) << "a skipped pair takes no sequence";
  EXPECT_EQ(camera.Grab(&frame, 1000 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("000004_left.png is 32x24, the recording's first pair 64x48"),
            std::string::npos)
      << camera.last_error();
  EXPECT_EQ(camera.bad_pairs(), 2u);
}

TEST(FilesCamera, RefusesAFolderWithoutPairsOrWithAHalfPair) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "refused");
  FilesCameraOptions options;
  options.dir = dir / "missing";
  EXPECT_THROW(
      {
        try {
          FilesStereoCamera camera(options);
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("missing is not a folder"), std::string::npos)
              << e.what();
          throw;
        }
      },
      std::runtime_error);
  fs::create_directories(dir / "empty");
  options.dir = dir / "empty";
  try {
    FilesStereoCamera camera(options);
    ADD_FAILURE() << "an empty folder was taken";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no NAME_left.png in"), std::string::npos) << e.what();
  }
  WritePairs(dir / "half", 1, 1);
  fs::remove(dir / "half/000001_right.png");
  options.dir = dir / "half";
  try {
    FilesStereoCamera camera(options);
    ADD_FAILURE() << "a left image without its right one was taken";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("000001_left.png has no 000001_right.png"),
              std::string::npos)
        << e.what();
  }
}

TEST(FilesCamera, TakesASimRecordFolderAndTheEyesCalibrations) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "record");
  WritePairs(dir / "frames", 1, 1);
  hal::CameraIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = k.fy = 51.5;
  k.cx = 31.0;
  k.cy = 23.5;
  SaveCameraIntrinsics(dir / "left.yml", k);
  FilesCameraOptions options;
  options.dir = dir;
  options.left_calibration = dir / "left.yml";
  FilesStereoCamera camera(options);
  EXPECT_EQ(camera.intrinsics(hal::Eye::kLeft).fx, 51.5);
  EXPECT_EQ(camera.intrinsics(hal::Eye::kLeft).cx, 31.0);
  // No file for the right eye: the iCub's nominal 320x240 intrinsics scaled to 64x48.
  EXPECT_NEAR(camera.intrinsics(hal::Eye::kRight).fx, 257.34 * 64 / 320, 1e-9);
  EXPECT_EQ(camera.intrinsics(hal::Eye::kRight).cx, 32.0);

  k.width = 320;
  k.height = 240;
  SaveCameraIntrinsics(dir / "other-size.yml", k);
  options.right_calibration = dir / "other-size.yml";
  try {
    FilesStereoCamera other(options);
    ADD_FAILURE() << "a calibration of another image size was taken";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "other-size.yml: calibrated at 320x240, but the right camera gives 64x48"),
              std::string::npos)
        << e.what();
  }
}

TEST(OpencvCamera, GrabsBothEyesFromOpenCvSourcesAndOpensThemAgainAfterTheyEnd) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "opencv");
  WritePairs(dir, 0, 3);
  OpencvCameraOptions options;
  options.left = (dir / "%06d_left.png").string();
  options.right = (dir / "%06d_right.png").string();
  options.api = CaptureApi::kImages;
  options.reopen_period_s = 0.05;
  OpencvStereoCamera camera(options);  // reads pair 0 to learn the sizes
  EXPECT_EQ(camera.intrinsics(hal::Eye::kLeft).width, 64);
  EXPECT_EQ(camera.intrinsics(hal::Eye::kRight).height, 48);
  hal::StereoFrame frame;
  for (int i = 1; i <= 2; ++i) {
    const std::int64_t before = rt::MonotonicNanos();
    ASSERT_EQ(camera.Grab(&frame, 100 * kMs), hal::Status::kOk) << camera.last_error();
    EXPECT_EQ(PairIndex(frame), i);
    EXPECT_EQ(frame.sequence, static_cast<std::uint64_t>(i));
    EXPECT_GE(frame.left_capture_ns, before);
    EXPECT_GE(frame.right_capture_ns, frame.left_capture_ns) << "the left eye is grabbed first";
  }
  const std::int64_t ended_at = rt::MonotonicNanos();
  EXPECT_EQ(camera.Grab(&frame, 100 * kMs), hal::Status::kFault);
  EXPECT_NE(camera.last_error().find("the left eye (" + options.left +
                                     ") gave no frame (ended, stopped or unplugged)"),
            std::string::npos)
      << camera.last_error();
  // Opened again once the reopen period has passed since the end, never before: every grab
  // until then faults, the first that succeeds comes after it.
  hal::Status status = hal::Status::kFault;
  std::int64_t reopened_at = 0;
  for (const std::int64_t give_up = ended_at + 5000 * kMs; rt::MonotonicNanos() < give_up;) {
    status = camera.Grab(&frame, 100 * kMs);
    if (status != hal::Status::kFault) {
      reopened_at = rt::MonotonicNanos();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(status, hal::Status::kOk) << camera.last_error();
  EXPECT_GE(reopened_at - ended_at, 50 * kMs) << "opened again before the reopen period";
  EXPECT_EQ(PairIndex(frame), 0) << "opened again: the sequence from its start";
  EXPECT_EQ(frame.sequence, 3u);
}

TEST(OpencvCamera, AnEyeOfAnotherSizeThanItsCalibrationIsRefused) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "opencv-size");
  WritePairs(dir, 0, 2);
  hal::CameraIntrinsics k;  // calibrated at 320x240
  SaveCameraIntrinsics(dir / "left.yml", k);
  OpencvCameraOptions options;
  options.left = (dir / "%06d_left.png").string();
  options.right = (dir / "%06d_right.png").string();
  options.api = CaptureApi::kImages;
  options.left_calibration = dir / "left.yml";
  try {
    OpencvStereoCamera camera(options);
    ADD_FAILURE() << "a 64x48 source was taken with a 320x240 calibration";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("calibrated at 320x240, but the left camera gives 64x48"),
              std::string::npos)
        << e.what();
  }
}

TEST(OpencvCamera, ADeviceThatIsNotThereIsAClearError) {
  OpencvCameraOptions options;
  options.left = "/dev/video-cubreach-none";
  options.right = "/dev/video-cubreach-none2";
  try {
    OpencvStereoCamera camera(options);
    ADD_FAILURE() << "a missing device opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(
        std::string(e.what()).find("the left eye's source /dev/video-cubreach-none does not open"),
        std::string::npos)
        << e.what();
  }
}

TEST(CameraRegistry, TheOpencvAndFilesBackendsAreRegisteredWithTheirOptions) {
  RegisterBackends();
  ASSERT_TRUE(hal::Cameras().Has("opencv"));
  ASSERT_TRUE(hal::Cameras().Has("files"));
  hal::BackendSelection selection;
  selection.backend = "opencv";
  selection.options.node = YAML::Load("{left: /dev/video2, api: v4l2, fourcc: MJPG}");
  const std::string checked = hal::Cameras().Check(selection);
  EXPECT_NE(checked.find("left: /dev/video2"), std::string::npos) << checked;
  EXPECT_NE(checked.find("right: /dev/video1"), std::string::npos) << checked;
  selection.options.node = YAML::Load("{api: dshow}");
  try {
    hal::Cameras().Check(selection);
    ADD_FAILURE() << "an unknown capture API was taken";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("api"), std::string::npos) << e.what();
  }
  selection.backend = "files";
  selection.options.node = YAML::Load("{rate_hz: 30}");
  try {
    hal::Cameras().Check(selection);
    ADD_FAILURE() << "a files camera without its folder was taken";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("dir"), std::string::npos) << e.what();
  }

  const fs::path dir = test_support::FreshTempDir("cvcam", "registry");
  WritePairs(dir, 1, 1);
  selection.options.node = YAML::Load("{dir: " + dir.string() + ", rate_hz: 100}");
  std::unique_ptr<hal::StereoCamera> camera = hal::Cameras().Create(selection);
  hal::StereoFrame frame;
  ASSERT_EQ(camera->Grab(&frame, 100 * kMs), hal::Status::kOk);
  EXPECT_EQ(PairIndex(frame), 1);
}

}  // namespace
}  // namespace cubreach::cv_camera
