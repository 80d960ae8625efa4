// `cubreach camera grab --config FILE` as a process: the cameras a daemon config names, as
// cubreachd opens them (here recorded pairs), saved again as PNG.

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach::cv_camera {
namespace {

namespace fs = std::filesystem;

// Pair `i`: left pixels (i, 10, 20), right pixels (i, 30, 40), as cv_camera_test.cc writes them.
void WritePairs(const fs::path& dir, int count) {
  fs::create_directories(dir);
  for (int i = 1; i <= count; ++i) {
    const std::string name = fmt::format("{:06}", i);
    ASSERT_TRUE(cv::imwrite((dir / (name + "_left.png")).string(),
                            cv::Mat(48, 64, CV_8UC3, cv::Scalar(i, 10, 20))));
    ASSERT_TRUE(cv::imwrite((dir / (name + "_right.png")).string(),
                            cv::Mat(48, 64, CV_8UC3, cv::Scalar(i, 30, 40))));
  }
}

TEST(CameraGrabVerb, GrabsFromTheCamerasOfADaemonConfig) {
  const fs::path dir = test_support::FreshTempDir("cvcam", "grab-verb");
  WritePairs(dir / "recorded", 3);
  const std::string daemon =
      test_support::ReadText(fs::path(CUBREACH_SOURCE_DIR) / "config/fake.yaml");
  std::ofstream(dir / "files.yaml")
      << daemon << "cameras:\n  backend: files\n  options: {dir: " << (dir / "recorded").string()
      << ", rate_hz: 100}\n";
  std::string out, err;
  ASSERT_EQ(
      test_support::Run({CUBREACH_EXE, "camera", "grab", "--config", (dir / "files.yaml").string(),
                         "--count", "2", "--save", (dir / "saved").string()},
                        dir / "grab", &out, &err, {}, std::chrono::seconds(60)),
      0)
      << out << err;
  EXPECT_NE(out.find("files (" + (dir / "files.yaml").string() + "): 64x48, fx 51.47"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("pair 2: "), std::string::npos) << out;
  const cv::Mat saved = cv::imread((dir / "saved/000002_right.png").string());
  ASSERT_FALSE(saved.empty());
  EXPECT_EQ(saved.at<cv::Vec3b>(5, 5), cv::Vec3b(2, 30, 40)) << "the second pair, right eye";

  // Three pairs, four asked: the recording's end is the error.
  ASSERT_EQ(test_support::Run({CUBREACH_EXE, "camera", "grab", "--config",
                               (dir / "files.yaml").string(), "--count", "4"},
                              dir / "grab-end", &out, &err, {}, std::chrono::seconds(60)),
            1);
  EXPECT_NE(err.find("ended after 3 pairs"), std::string::npos) << err;

  // The simulator's own cameras are not a camera backend.
  std::ofstream(dir / "robot.yaml") << daemon;
  ASSERT_EQ(
      test_support::Run({CUBREACH_EXE, "camera", "grab", "--config", (dir / "robot.yaml").string()},
                        dir / "grab-robot", &out, &err, {}, std::chrono::seconds(60)),
      2);
  EXPECT_NE(err.find("robot.yaml: cameras: 'robot' are the robot backend's own"), std::string::npos)
      << err;
}

}  // namespace
}  // namespace cubreach::cv_camera
