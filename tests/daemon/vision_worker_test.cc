// The daemon's vision thread on its own (VisionWorker), fed the fake backend's stereo pairs of
// a synthetic ball: a camera failure is counted and reported with its reason, and frames
// resume after it; a reload's settings are handed over before the next frame; the
// controller's hints become search windows. Before VisionWorker these could only be reached
// through the whole Activities (a robot, a controller, a model).

#include "apps/cubreachd/vision_worker.h"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "core/config_schema.h"
#include "hal/fake/fake_robot.h"
#include "vision/color_database.h"
#include "vision/color_model.h"
#include "vision/pipeline.h"
#include "vision/testing/synthetic_scene.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// Hues of the ball and the five markers (OpenCV units), and their names in the database.
constexpr double kHues[6] = {2.0, 30.0, 60.0, 90.0, 120.0, 150.0};
const char* const kNames[6] = {"ball", "yellow", "green", "cyan", "blue", "magenta"};

// Polls `done` until it holds or a generous deadline passes (the machine may be busy).
bool Eventually(const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return done();
}

// The fake backend's cameras, which can also fail with a reason and come back.
class UnpluggableCamera final : public hal::StereoCamera {
 public:
  hal::CameraIntrinsics intrinsics(hal::Eye eye) const override { return fake_.intrinsics(eye); }
  hal::Status Grab(hal::StereoFrame* frame, std::int64_t timeout_ns) override {
    {
      const std::lock_guard lock(mutex_);
      if (!why_.empty()) return hal::Status::kFault;
    }
    return fake_.Grab(frame, timeout_ns);
  }
  std::string last_error() const override {
    const std::lock_guard lock(mutex_);
    return why_;
  }
  void Fail(std::string why) {
    const std::lock_guard lock(mutex_);
    why_ = std::move(why);
  }
  void Restore() { Fail(""); }
  void Push(hal::StereoFrame frame) { fake_.Push(std::move(frame)); }

 private:
  hal::fake::FakeStereoCamera fake_;
  mutable std::mutex mutex_;
  std::string why_;  // non-empty: unplugged
};

class VisionWorkerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cubreach-vision-worker-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    // Each colour learnt from a ball of its hue alone, as the demo's colour learning does.
    vision::ColorDatabase db;
    for (int i = 0; i < 6; ++i) {
      vision::testing::SceneOptions o;
      o.seed = 100 + static_cast<std::uint64_t>(i);
      o.avoid_hues.assign(std::begin(kHues), std::end(kHues));
      o.hue_gap = 12.0;
      const vision::testing::Ball b{160.0, 120.0, 28.0,
                                    vision::testing::HsvToBgr(kHues[i], 0.85, 0.9)};
      const auto scene = vision::testing::RenderScene(o, std::span(&b, 1));
      db.Put(vision::LearnColor(scene.bgr, scene.visible_masks[0], kNames[i]));
    }
    db.Save(dir_ / "colors.yaml");
    db.Save(dir_ / "colors-reloaded.yaml");
    config_.colors = dir_ / "colors.yaml";
    for (const char* name : kNames) config_.objects.push_back({.color = name});
    // A short wait per grab, so that the thread comes round to a reload soon.
    config_.grab_timeout_s = 0.02;
  }
  void TearDown() override {
    worker_.reset();
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  void StartWorker() {
    worker_ =
        std::make_unique<VisionWorker>(config_, VisionWorker::MakePipeline(config_), &camera_,
                                       &events_, detections_, hints_, std::array{1, 2, 3, 4, 5});
    worker_->Start();
  }

  // A pair of the ball (object 0) in front of clutter, the same image in both eyes.
  void PushBallFrame(std::int64_t capture_ns) {
    vision::testing::SceneOptions o;
    o.avoid_hues.assign(std::begin(kHues), std::end(kHues));
    o.hue_gap = 12.0;
    const vision::testing::Ball b{150.0, 110.0, 24.0,
                                  vision::testing::HsvToBgr(kHues[0], 0.85, 0.9)};
    hal::StereoFrame frame;
    frame.left = vision::testing::RenderScene(o, std::span(&b, 1)).bgr;
    frame.right = frame.left.clone();
    frame.left_capture_ns = frame.right_capture_ns = capture_ns;
    camera_.Push(std::move(frame));
  }

  // Waits until the worker has published `frames` frames; then the newest detections.
  vision::StereoDetections WaitForFrames(std::uint64_t frames) {
    EXPECT_TRUE(Eventually([&] { return worker_->Stats().frames >= frames; }))
        << "frames: " << worker_->Stats().frames << ", waiting for " << frames;
    detections_.Update();
    return detections_.read_buffer();
  }

  // The queued events as cubreachd's log thread writes them (only once the worker stopped:
  // the vision thread logs through spdlog's default logger too).
  std::string DrainEvents() {
    std::ostringstream text;
    auto logger = std::make_shared<spdlog::logger>(
        "vision-worker-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(text));
    logger->set_pattern("%v");
    const auto previous = spdlog::default_logger();
    spdlog::set_default_logger(logger);
    events_.Drain();
    spdlog::set_default_logger(previous);
    return text.str();
  }

  fs::path dir_;
  app::VisionConfig config_;
  UnpluggableCamera camera_;
  rt::EventLog events_;
  rt::TripleBuffer<vision::StereoDetections> detections_{vision::StereoDetections{}};
  rt::TripleBuffer<control::VisionHints> hints_{control::VisionHints{}};
  std::unique_ptr<VisionWorker> worker_;
};

TEST_F(VisionWorkerTest, ACameraFailureIsReportedWithItsReasonAndFramesResumeAfterIt) {
  StartWorker();
  EXPECT_TRUE(worker_->Stats().running);
  EXPECT_EQ(worker_->age_s(0), std::numeric_limits<double>::infinity());  // no frame yet
  PushBallFrame(1'000'000'000);
  const vision::StereoDetections first = WaitForFrames(1);
  EXPECT_EQ(first.sequence, 1u);
  EXPECT_TRUE(first.eye(hal::Eye::kLeft).objects[0].found);
  EXPECT_TRUE(first.eye(hal::Eye::kRight).objects[0].found);
  EXPECT_EQ(worker_->last_capture_ns(), 1'000'000'000);
  EXPECT_DOUBLE_EQ(worker_->age_s(1'250'000'000), 0.25);
  EXPECT_FALSE(worker_->Stats().cameras_failed);
  EXPECT_EQ(worker_->Stats().camera_error, "");

  camera_.Fail("usb 3-1: camera unplugged");
  ASSERT_TRUE(Eventually([&] { return worker_->Stats().cameras_failed; }));
  VisionStats failed = worker_->Stats();
  EXPECT_EQ(failed.camera_error, "usb 3-1: camera unplugged");
  EXPECT_EQ(failed.frames, 1u);
  EXPECT_TRUE(failed.running);  // it asks again

  camera_.Restore();
  PushBallFrame(2'000'000'000);
  const vision::StereoDetections second = WaitForFrames(2);
  EXPECT_EQ(second.sequence, 2u);
  EXPECT_TRUE(second.eye(hal::Eye::kLeft).objects[0].found);
  EXPECT_EQ(worker_->last_capture_ns(), 2'000'000'000);
  const VisionStats back = worker_->Stats();
  EXPECT_FALSE(back.cameras_failed);
  EXPECT_EQ(back.camera_error, "usb 3-1: camera unplugged");  // kept for `status`

  worker_->Stop();
  EXPECT_FALSE(worker_->Stats().running);
  EXPECT_NE(DrainEvents().find("vision: frames again from sequence 2"), std::string::npos);
}

TEST_F(VisionWorkerTest, AReloadIsHandedOverBeforeTheNextFrame) {
  StartWorker();
  PushBallFrame(1'000'000'000);
  EXPECT_TRUE(WaitForFrames(1).eye(hal::Eye::kLeft).objects[0].found);
  EXPECT_EQ(worker_->Stats().colors, config_.colors.string());

  // Settings that cannot be used are refused here, and the running ones stay.
  app::VisionConfig unknown = config_;
  unknown.objects[3].color = "purple";
  EXPECT_THROW(worker_->RetuneVision(unknown), config::ConfigError);

  // A ball bigger than any blob: the reloaded pipeline finds none in the next frame.
  app::VisionConfig reloaded = config_;
  reloaded.colors = dir_ / "colors-reloaded.yaml";
  reloaded.objects[0].min_area_px = 1'000'000;
  worker_->RetuneVision(reloaded);
  ASSERT_TRUE(Eventually([&] { return worker_->Stats().reloads == 1; }));
  EXPECT_EQ(worker_->Stats().colors, reloaded.colors.string());
  PushBallFrame(2'000'000'000);
  const vision::StereoDetections after = WaitForFrames(2);
  EXPECT_EQ(after.sequence, 2u);
  EXPECT_FALSE(after.eye(hal::Eye::kLeft).objects[0].found);
  EXPECT_EQ(after.eye(hal::Eye::kLeft).objects[0].status, vision::DetectionStatus::kTooSmall)
      << vision::ToString(after.eye(hal::Eye::kLeft).objects[0].status);
  EXPECT_EQ(worker_->Stats().reloads, 1u);
}

TEST_F(VisionWorkerTest, TheControllersHintsBecomeSearchWindows) {
  StartWorker();
  PushBallFrame(1'000'000'000);
  const vision::StereoDetections whole = WaitForFrames(1);
  EXPECT_FALSE(whole.eye(hal::Eye::kLeft).objects[1].window_used);  // no hints yet

  control::VisionHints hints;
  hints.valid = true;
  hints.markers.fill(100.0);  // every marker predicted at (100, 100) in both eyes
  hints_.Write(hints);
  PushBallFrame(2'000'000'000);
  const vision::StereoDetections windowed = WaitForFrames(2);
  for (const hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    for (int object = 1; object <= 5; ++object)
      EXPECT_TRUE(windowed.eye(eye).objects[static_cast<std::size_t>(object)].window_used)
          << "object " << object;
    EXPECT_FALSE(windowed.eye(eye).objects[0].window_used);  // the ball is searched whole
  }
}

}  // namespace
}  // namespace cubreach::daemon
