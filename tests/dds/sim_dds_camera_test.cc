// `cubreach sim --dds` as a process publishes its rendered eyes on DDS (loopback only: the
// simulator's transport defaults, lo, no multicast, 127.0.0.1 the peer), and the `dds` camera
// backend in this process pairs them. The scene is static (the ball rests on the table, the
// robot holds its pose, no sensor noise), so that every pair equals the one the lock-step
// simulator renders and `cubreach sim --record` writes as PNG: the reference.

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "drivers/dds_camera/dds_stereo_camera.h"
#include "rt/clock.h"
#include "tests/support/build_paths.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach::dds_camera {
namespace {

using namespace std::chrono_literals;
constexpr std::int64_t kSecond = 1'000'000'000;

// A domain no other test process uses meanwhile (tests/support/dds_loopback.h).
int Domain() {
  return test_support::LockDdsDomain();
}

// The last pair the lock-step simulator records of `scenario` in `duration_s` (PNG, BGR).
std::pair<cv::Mat, cv::Mat> ReferencePair(const std::filesystem::path& scenario,
                                          const std::filesystem::path& dir) {
  std::string out, err;
  const int code = test_support::Run({CUBREACH_EXE, "sim", "--scenario", scenario.string(),
                                      "--duration", "1", "--record", (dir / "rec").string()},
                                     dir / "record", &out, &err);
  EXPECT_EQ(code, 0) << out << err;
  std::vector<std::filesystem::path> lefts;
  for (const auto& entry : std::filesystem::directory_iterator(dir / "rec" / "frames")) {
    const std::string name = entry.path().filename().string();
    if (name.ends_with("_left.png")) lefts.push_back(entry.path());
  }
  EXPECT_FALSE(lefts.empty());
  if (lefts.empty()) return {};
  std::sort(lefts.begin(), lefts.end());
  std::string right = lefts.back().string();
  right.replace(right.size() - 9, 9, "_right.png");
  return {cv::imread(lefts.back().string(), cv::IMREAD_COLOR), cv::imread(right, cv::IMREAD_COLOR)};
}

// Pixels of the ball's red (the default scenario's ball) in a BGR image.
int RedPixels(const cv::Mat& bgr) {
  int n = 0;
  for (int r = 0; r < bgr.rows; ++r) {
    for (int c = 0; c < bgr.cols; ++c) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(r, c);
      if (p[2] > 120 && p[1] < 60 && p[0] < 60) ++n;
    }
  }
  return n;
}

TEST(SimDds, TheSimulatorsEyesArriveThroughTheDdsCameraAsRendered) {
  const std::filesystem::path dir = test_support::FreshTempDir("sim-dds", "eyes");
  const std::filesystem::path scenario =
      std::filesystem::path(CUBREACH_SOURCE_DIR) / "config/scenarios/default.yaml";
  const auto [ref_left, ref_right] = ReferencePair(scenario, dir);
  ASSERT_FALSE(ref_left.empty());
  ASSERT_FALSE(ref_right.empty());
  ASSERT_GT(RedPixels(ref_left), 50) << "the reference shows no ball";

  const int domain = Domain();
  test_support::Process sim({CUBREACH_EXE, "sim", "--scenario", scenario.string(), "--dds",
                             "--dds-domain", std::to_string(domain)},
                            dir / "sim");
  ASSERT_TRUE(sim.started());

  DdsCameraOptions options;
  options.domain_id = domain;
  DdsStereoCamera camera(options);
  hal::StereoFrame frame;
  std::uint64_t previous_sequence = 0;
  std::int64_t previous_stamp = 0;
  for (int i = 0; i < 5; ++i) {
    // The first waits for the simulator's start and its renderer's.
    const std::int64_t timeout = (i == 0 ? 60 : 5) * kSecond;
    ASSERT_EQ(camera.Grab(&frame, timeout), hal::Status::kOk)
        << "pair " << i << "; " << camera.last_rejection() << "\n"
        << sim.out() << sim.err();
    EXPECT_GT(frame.sequence, previous_sequence);
    EXPECT_GT(frame.left_capture_ns, previous_stamp);
    // Stamped on the wall clock there, mapped back to this host's monotonic clock here: the
    // pair's age is that of a frame a few renders old, not of a clock offset.
    const std::int64_t age = rt::MonotonicNanos() - frame.left_capture_ns;
    EXPECT_GT(age, -kSecond / 10) << age;
    EXPECT_LT(age, kSecond) << age;
    EXPECT_EQ(frame.left_capture_ns, frame.right_capture_ns);  // both eyes of one instant
    previous_sequence = frame.sequence;
    previous_stamp = frame.left_capture_ns;
  }
  EXPECT_EQ(camera.counters().rejected(), 0u);
  ASSERT_EQ(frame.left.size(), ref_left.size());
  EXPECT_EQ(cv::norm(frame.left, ref_left, cv::NORM_INF), 0) << "left differs";
  EXPECT_EQ(cv::norm(frame.right, ref_right, cv::NORM_INF), 0) << "right differs";
  EXPECT_GT(RedPixels(frame.left), 50);
  EXPECT_GT(RedPixels(frame.right), 50);

  sim.Signal(SIGTERM);
  EXPECT_EQ(sim.Wait(20s), 0) << sim.err();
  EXPECT_NE(sim.out().find("stereo pairs on DDS"), std::string::npos) << sim.out();
}

}  // namespace
}  // namespace cubreach::dds_camera
