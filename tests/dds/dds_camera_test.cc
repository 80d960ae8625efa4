// The `dds` camera backend and its publisher (drivers/dds_camera) in one process, through
// Cyclone DDS on loopback (the options' transport defaults: lo, no multicast, 127.0.0.1 as
// the only peer), each test in a DDS domain of its own.

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "core/config_schema.h"
#include "dds/participant.h"
#include "drivers/dds_camera/dds_frame_publisher.h"
#include "drivers/dds_camera/dds_stereo_camera.h"
#include "hal/backend_registry.h"
#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "rt/clock.h"
#include "tests/support/dds_loopback.h"

namespace cubreach::dds_camera {
namespace {

using namespace std::chrono_literals;
constexpr std::int64_t kMs = 1'000'000;

// A domain no other test process uses meanwhile (tests/support/dds_loopback.h).
int FreeDomain() {
  return test_support::LockDdsDomain();
}

DdsCameraOptions CameraOptions(int domain, int width = 64, int height = 48) {
  DdsCameraOptions o;
  o.domain_id = domain;
  o.width = width;
  o.height = height;
  return o;
}

hal::StereoFrame RandomPair(int width, int height, std::uint32_t seed, std::int64_t left_ns,
                            std::int64_t right_ns) {
  cv::RNG rng(seed);
  hal::StereoFrame f;
  f.left.create(height, width, CV_8UC3);
  f.right.create(height, width, CV_8UC3);
  rng.fill(f.left, cv::RNG::UNIFORM, 0, 256);
  rng.fill(f.right, cv::RNG::UNIFORM, 0, 256);
  f.left_capture_ns = left_ns;
  f.right_capture_ns = right_ns;
  return f;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// Waits until the publisher's writers and the camera's readers have met.
void WaitMatched(const DdsFramePublisher& publisher, const DdsStereoCamera& camera) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (publisher.matched() > 0 && camera.matched(hal::Eye::kLeft) > 0 &&
        camera.matched(hal::Eye::kRight) > 0) {
      return;
    }
    std::this_thread::sleep_for(10ms);
  }
  FAIL() << "the publisher and the camera did not discover each other";
}

struct Rig {
  explicit Rig(int domain, DdsCameraOptions options = {}) {
    options.domain_id = domain;
    participant = std::make_shared<dds::Participant>([&] {
      dds::DdsConfig c;
      c.domain_id = domain;
      c.enabled = true;
      return c;
    }());
    camera = std::make_unique<DdsStereoCamera>(options, participant);
    DdsFramePublisherOptions po;
    po.max_rate_hz = 0;  // every pair
    publisher = std::make_unique<DdsFramePublisher>(participant, po);
  }
  std::shared_ptr<dds::Participant> participant;
  std::unique_ptr<DdsStereoCamera> camera;
  std::unique_ptr<DdsFramePublisher> publisher;
};

TEST(DdsCamera, GrabsPairsPixelEqualToThePublishedOnes) {
  Rig rig(FreeDomain(), CameraOptions(0));
  WaitMatched(*rig.publisher, *rig.camera);
  // Best effort: a pair may be lost on the way, so pairs go out until three came back.
  std::map<std::int64_t, hal::StereoFrame> sent;  // by left stamp
  hal::StereoFrame got;
  int received = 0;
  std::uint64_t last_sequence = 0;
  for (std::uint32_t k = 1; k <= 200 && received < 3; ++k) {
    const std::int64_t t = rt::MonotonicNanos();
    hal::StereoFrame pair = RandomPair(64, 48, k, t, t + 2 * kMs);  // within 5 ms
    sent[t] = pair;
    ASSERT_TRUE(rig.publisher->Publish(pair));
    if (rig.camera->Grab(&got, 50 * kMs) != hal::Status::kOk) continue;
    ++received;
    auto it = sent.find(got.left_capture_ns);
    ASSERT_NE(it, sent.end()) << "a pair stamped " << got.left_capture_ns << " was never sent";
    EXPECT_EQ(got.right_capture_ns, it->second.right_capture_ns);
    EXPECT_TRUE(Equal(got.left, it->second.left));
    EXPECT_TRUE(Equal(got.right, it->second.right));
    EXPECT_GT(got.sequence, last_sequence);
    last_sequence = got.sequence;
  }
  EXPECT_EQ(received, 3);
  EXPECT_EQ(rig.camera->counters().rejected(), 0u);
  EXPECT_EQ(rig.camera->counters().pairs, 3u);
  EXPECT_EQ(rig.camera->intrinsics(hal::Eye::kLeft).width, 64);
}

TEST(DdsCamera, AcceptsBgr8AndStepsWiderThanARow) {
  Rig rig(FreeDomain(), CameraOptions(0, 4, 2));
  WaitMatched(*rig.publisher, *rig.camera);
  dds::Endpoint writer[2] = {
      {*rig.participant, dds::Endpoint::Kind::kWriter, "cubreach/left/image_raw",
       &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash, dds::kImageQos},
      {*rig.participant, dds::Endpoint::Kind::kWriter, "cubreach/right/image_raw",
       &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash, dds::kImageQos}};
  // 4x2 bgr8 with a step of 16 (4 bytes of padding per row).
  std::vector<std::uint8_t> data(32);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::uint8_t>(i * 7);
  char encoding[] = "bgr8";
  char frame_id[] = "";
  hal::StereoFrame got;
  bool ok = false;
  for (int k = 0; k < 100 && !ok; ++k) {
    const ros2::Time stamp = ros2::TimeFromNanos(rt::RealtimeNanos());
    sensor_msgs_msg_dds__Image_ msg{};
    msg.header.stamp = {stamp.sec, stamp.nanosec};
    msg.header.frame_id = frame_id;
    msg.width = 4;
    msg.height = 2;
    msg.encoding = encoding;
    msg.step = 16;
    msg.data = {32, 32, data.data(), false};
    for (auto& w : writer) ASSERT_EQ(w.Write(&msg), DDS_RETCODE_OK);
    ok = rig.camera->Grab(&got, 50 * kMs) == hal::Status::kOk;
  }
  ASSERT_TRUE(ok);
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 4; ++c) {
      for (int ch = 0; ch < 3; ++ch) {
        EXPECT_EQ(got.left.at<cv::Vec3b>(r, c)[ch], data[r * 16 + c * 3 + ch]);
        EXPECT_EQ(got.right.at<cv::Vec3b>(r, c)[ch], data[r * 16 + c * 3 + ch]);
      }
    }
  }
}

TEST(DdsCamera, ImagesStampedFurtherApartThanTheToleranceAreNotPaired) {
  DdsCameraOptions options = CameraOptions(0);
  options.pair_tolerance_s = 0.005;
  Rig rig(FreeDomain(), options);
  WaitMatched(*rig.publisher, *rig.camera);
  hal::StereoFrame got;
  // 6 ms apart: never one pair, however many come.
  for (std::uint32_t k = 1; k <= 10; ++k) {
    const std::int64_t t = rt::MonotonicNanos();
    rig.publisher->Publish(RandomPair(64, 48, k, t, t + 6 * kMs));
    EXPECT_EQ(rig.camera->Grab(&got, 30 * kMs), hal::Status::kTimeout) << k;
  }
  EXPECT_EQ(rig.camera->counters().pairs, 0u);
  EXPECT_GT(rig.camera->counters().received, 0u);
  // 4 ms apart: pairs.
  bool paired = false;
  for (std::uint32_t k = 11; k <= 100 && !paired; ++k) {
    const std::int64_t t = rt::MonotonicNanos();
    rig.publisher->Publish(RandomPair(64, 48, k, t, t + 4 * kMs));
    paired = rig.camera->Grab(&got, 50 * kMs) == hal::Status::kOk;
  }
  ASSERT_TRUE(paired);
  EXPECT_EQ(got.right_capture_ns - got.left_capture_ns, 4 * kMs);
}

TEST(DdsCamera, MalformedImagesAreCountedAndDropped) {
  Rig rig(FreeDomain(), CameraOptions(0, 4, 2));
  WaitMatched(*rig.publisher, *rig.camera);
  dds::Endpoint left(*rig.participant, dds::Endpoint::Kind::kWriter, "cubreach/left/image_raw",
                     &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash,
                     dds::kImageQos);
  dds::Endpoint right(*rig.participant, dds::Endpoint::Kind::kWriter, "cubreach/right/image_raw",
                      &sensor_msgs_msg_dds__Image__desc, ros2::TypeOf<ros2::Image>().type_hash,
                      dds::kImageQos);
  std::vector<std::uint8_t> data(24, 200);
  char rgb8[] = "rgb8";
  char mono8[] = "mono8";
  char frame_id[] = "";
  const auto make = [&](char* encoding, std::uint32_t width, std::uint32_t step,
                        std::uint32_t bytes) {
    const ros2::Time stamp = ros2::TimeFromNanos(rt::RealtimeNanos());
    sensor_msgs_msg_dds__Image_ msg{};
    msg.header.stamp = {stamp.sec, stamp.nanosec};
    msg.header.frame_id = frame_id;
    msg.width = width;
    msg.height = 2;
    msg.encoding = encoding;
    msg.step = step;
    msg.data = {bytes, bytes, data.data(), false};
    return msg;
  };
  hal::StereoFrame got;
  // Until each kind was seen once (best effort may lose one): none is ever a pair.
  for (int k = 0; k < 100; ++k) {
    const DdsCameraCounters c = rig.camera->counters();
    if (c.malformed >= 2 && c.bad_encoding >= 1 && c.wrong_size >= 1) break;
    const auto truncated = make(rgb8, 4, 12, 23);  // 12 · 2 = 24 bytes needed
    const auto short_step = make(rgb8, 4, 11, 24);
    const auto mono = make(mono8, 4, 4, 8);
    const auto wide = make(rgb8, 5, 15, 24);  // refused for its size before its bytes are read
    ASSERT_EQ(left.Write(&truncated), DDS_RETCODE_OK);
    ASSERT_EQ(right.Write(&short_step), DDS_RETCODE_OK);
    std::this_thread::sleep_for(2ms);
    ASSERT_EQ(left.Write(&mono), DDS_RETCODE_OK);
    ASSERT_EQ(right.Write(&wide), DDS_RETCODE_OK);
    EXPECT_EQ(rig.camera->Grab(&got, 20 * kMs), hal::Status::kTimeout);
  }
  const DdsCameraCounters c = rig.camera->counters();
  EXPECT_GE(c.malformed, 2u);
  EXPECT_GE(c.bad_encoding, 1u);
  EXPECT_GE(c.wrong_size, 1u);
  EXPECT_EQ(c.pairs, 0u);
  EXPECT_FALSE(rig.camera->last_rejection().empty());
  // Good images still pair afterwards.
  bool paired = false;
  for (int k = 0; k < 100 && !paired; ++k) {
    const auto good = make(rgb8, 4, 12, 24);
    ASSERT_EQ(left.Write(&good), DDS_RETCODE_OK);
    ASSERT_EQ(right.Write(&good), DDS_RETCODE_OK);
    paired = rig.camera->Grab(&got, 50 * kMs) == hal::Status::kOk;
  }
  EXPECT_TRUE(paired);
  // rgb8 200,200,200 is the same in BGR.
  EXPECT_EQ(got.left.at<cv::Vec3b>(1, 3), cv::Vec3b(200, 200, 200));
}

// A publisher and a camera with participants of their own in one domain of one process: the
// domain outlives the first participant made in it (deleting a domain deletes its participants).
TEST(DdsCamera, ParticipantsOfTheirOwnShareTheProcesssDomain) {
  const int domain = FreeDomain();
  dds::DdsTransport transport;
  transport.domain_id = domain;
  DdsFramePublisherOptions po;
  po.max_rate_hz = 0;
  // The first publisher makes the domain; the camera joins it; the publisher goes first.
  auto publisher = std::make_unique<DdsFramePublisher>(transport, po);
  DdsStereoCamera camera(CameraOptions(domain));
  for (int round = 0; round < 2; ++round) {
    if (round == 1) {
      publisher.reset();
      publisher = std::make_unique<DdsFramePublisher>(transport, po);
    }
    WaitMatched(*publisher, camera);
    hal::StereoFrame got;
    bool ok = false;
    for (std::uint32_t k = 1; k <= 100 && !ok; ++k) {
      const std::int64_t t = rt::MonotonicNanos();
      publisher->Publish(RandomPair(64, 48, k, t, t));
      ok = camera.Grab(&got, 50 * kMs) == hal::Status::kOk;
    }
    EXPECT_TRUE(ok) << "round " << round;
  }
}

TEST(DdsCamera, GrabTimesOutWhenNothingComes) {
  DdsStereoCamera camera(CameraOptions(FreeDomain()));
  hal::StereoFrame frame;
  const std::int64_t t0 = rt::MonotonicNanos();
  EXPECT_EQ(camera.Grab(&frame, 200 * kMs), hal::Status::kTimeout);
  const std::int64_t took = rt::MonotonicNanos() - t0;
  EXPECT_GE(took, 200 * kMs);
  EXPECT_LT(took, 1000 * kMs);
  EXPECT_EQ(frame.sequence, 0u);
  EXPECT_EQ(camera.Grab(&frame, 0), hal::Status::kTimeout);
}

TEST(DdsCamera, TheBackendTakesTheDaemonsTransportKeysAndChecksThem) {
  RegisterBackend();
  hal::BackendSelection selection = config::LoadString<hal::BackendSelection>(
      "backend: dds\noptions: {domain_id: 7, interface: lo, left_topic: eyes/l, right_topic: "
      "eyes/r, pair_tolerance_s: 0.01, width: 32, height: 24}\n",
      "cameras.yaml");
  const std::string effective = hal::Cameras().Check(selection);
  EXPECT_NE(effective.find("domain_id: 7"), std::string::npos) << effective;
  EXPECT_NE(effective.find("allow_multicast: false"), std::string::npos) << effective;
  EXPECT_NE(effective.find("127.0.0.1"), std::string::npos) << effective;
  for (const char* bad :
       {"{domain_id: 300}", "{left_topic: 'a b'}", "{interface: '<x>'}",
        "{left_topic: x, right_topic: x}", "{pair_tolerance_s: -1}", "{no_such_key: 1}"}) {
    selection = config::LoadString<hal::BackendSelection>(
        std::string("backend: dds\noptions: ") + bad + "\n", "cameras.yaml");
    EXPECT_THROW(hal::Cameras().Check(selection), config::ConfigError) << bad;
  }
}

TEST(DdsCamera, ImageTopicsAreUnderThePrefix) {
  EXPECT_EQ(ImageTopic("cubreach", hal::Eye::kLeft), "cubreach/left/image_raw");
  EXPECT_EQ(ImageTopic("/icub/cam/", hal::Eye::kRight), "icub/cam/right/image_raw");
  EXPECT_EQ(ImageTopic("", hal::Eye::kLeft), "left/image_raw");
}

}  // namespace
}  // namespace cubreach::dds_camera
