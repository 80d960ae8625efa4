#include "apps/cubreachd/dds_publisher.h"

#include <pthread.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <spdlog/spdlog.h>

#include "apps/common/recording_files.h"
#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"
#include "rt/clock.h"

namespace cubreach::daemon {
namespace {

builtin_interfaces_msg_dds__Time_ StampOf(std::int64_t realtime_ns) {
  const ros2::Time t = ros2::TimeFromNanos(realtime_ns);
  return {t.sec, t.nanosec};
}

// The cycles between two samples for `rate_hz` on a loop of `period_s`, at least 1.
std::uint64_t CyclesPerSample(double rate_hz, double period_s) {
  return std::max<std::uint64_t>(
      1, static_cast<std::uint64_t>(std::llround(1.0 / (rate_hz * period_s))));
}

}  // namespace

/// One topic's writer and what it has published.
struct DdsPublisher::Writer {
  Writer(const dds::Participant& participant, std::string_view topic,
         const dds_topic_descriptor_t* descriptor, std::string_view type_hash)
      : endpoint(participant, dds::Endpoint::Kind::kWriter, topic, descriptor, type_hash,
                 dds::kDefaultQos),
        ros_topic(topic) {}
  void Write(const void* sample) {
    const dds_return_t code = endpoint.Write(sample);
    if (code == DDS_RETCODE_OK) {
      published.fetch_add(1, std::memory_order_relaxed);
    } else if (failed.fetch_add(1, std::memory_order_relaxed) == 0) {
      spdlog::warn("cubreachd: dds: writing {}: {} (further failures are counted)",
                   endpoint.topic_name(), dds_strretcode(code));
    }
  }
  dds::Endpoint endpoint;
  std::string ros_topic;
  std::atomic<std::uint64_t> published{0};
  std::atomic<std::uint64_t> failed{0};
};

DdsPublisher::DdsPublisher(const dds::Participant& participant,
                           const std::vector<hal::JointGroup*>& groups, double loop_period_s,
                           std::function<nlohmann::json()> status,
                           const std::vector<std::string>& marker_names)
    : config_(participant.config()),
      groups_(groups),
      status_(std::move(status)),
      every_n_cycles_(CyclesPerSample(config_.joint_states_rate_hz, loop_period_s)),
      ring_(std::make_unique<rt::SpscRing<JointSample, 256>>()),
      frames_(std::make_unique<rt::SpscRing<FrameSample, 64>>()) {
  (void)rt::RealtimeOffsetNanos();  // read once, before the loop runs
  for (const hal::JointGroup* group : groups_) {
    for (const std::string& name : group->joint_names()) {
      if (joint_names_.size() < kMaxPublishedJoints) joint_names_.push_back(name);
    }
  }
  num_joints_ = joint_names_.size();
  for (std::string& name : joint_names_) name_pointers_.push_back(name.data());
  if (dds::Publishes(config_, dds::kJointStatesTopic)) {
    joints_ = std::make_unique<Writer>(participant, "joint_states",
                                       &sensor_msgs_msg_dds__JointState__desc,
                                       ros2::TypeOf<ros2::JointState>().type_hash);
  }
  if (dds::Publishes(config_, dds::kStatusTopic)) {
    status_writer_ =
        std::make_unique<Writer>(participant, "cubreach/status", &std_msgs_msg_dds__String__desc,
                                 ros2::TypeOf<ros2::String>().type_hash);
  }
  if (dds::Publishes(config_, dds::kBallTopic)) {
    ball_ = std::make_unique<Writer>(participant, "cubreach/ball",
                                     &geometry_msgs_msg_dds__PointStamped__desc,
                                     ros2::TypeOf<ros2::PointStamped>().type_hash);
  }
  if (dds::Publishes(config_, dds::kMarkersTopic) &&
      marker_names.size() == static_cast<std::size_t>(control::kNumMarkers)) {
    for (const std::string& name : marker_names) {
      markers_.push_back(std::make_unique<Writer>(participant, "cubreach/markers/" + name,
                                                  &geometry_msgs_msg_dds__PointStamped__desc,
                                                  ros2::TypeOf<ros2::PointStamped>().type_hash));
    }
  }
}

DdsPublisher::~DdsPublisher() {
  Stop();
}

void DdsPublisher::Start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { Run(); });
}

void DdsPublisher::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void DdsPublisher::Observe(const rt::CycleInfo& info, const DaemonCycle& cycle,
                           std::int64_t /*work_end_ns*/, const control::TelemetryRecord* record) {
  const std::int64_t stamp_ns = info.deadline_ns + rt::RealtimeOffsetNanos();  // as recordings
  // A frame once, in the first cycle that sees its record (a record stays the latest for
  // several cycles).
  if (record != nullptr && record->new_frame && record->cycle != last_frame_record_ &&
      (ball_ != nullptr || !markers_.empty())) {
    last_frame_record_ = record->cycle;
    FrameSample frame;
    frame.stamp_ns = stamp_ns;
    frame.ball = record->p_RootBall;
    frame.markers = record->p_RootMarkers;
    (void)frames_->TryPush(frame);
  }
  if (joints_ == nullptr || info.cycle % every_n_cycles_ != 0) return;
  JointSample sample;
  sample.stamp_ns = stamp_ns;
  sample.cycle = info.cycle;
  std::size_t j = 0;
  for (const hal::JointState& state : cycle.joint_states()) {
    for (std::size_t k = 0; k < state.position.size() && j < num_joints_; ++k, ++j) {
      sample.position[j] = state.position[k];
      sample.velocity[j] = k < state.velocity.size() ? state.velocity[k] : std::nan("");
    }
  }
  (void)ring_->TryPush(sample);
}

void DdsPublisher::Run() {
  pthread_setname_np(pthread_self(), "cubreachd-dds");
  using Clock = std::chrono::steady_clock;
  const auto status_period = std::chrono::duration<double>(1.0 / config_.status_rate_hz);
  const auto frame_period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / config_.ball_rate_hz));
  // Half a joint sample's period, within 1 … 20 ms: the ring never holds more than a few.
  const auto poll =
      std::chrono::duration<double>(std::clamp(0.5 / config_.joint_states_rate_hz, 0.001, 0.02));
  auto next_status = Clock::now();
  auto next_frame = Clock::now();
  JointSample sample;
  FrameSample frame;
  while (!stop_.load()) {
    while (ring_->TryPop(&sample)) PublishJoints(sample);
    const auto now = Clock::now();
    // At most the rate: a frame due (up to a tenth of a period early) is written, others
    // are left out; the newest pending is the one written.
    bool have_frame = false;
    while (frames_->TryPop(&frame)) have_frame = true;
    if (have_frame && now >= next_frame - frame_period / 10) {
      PublishFrame(frame);
      next_frame = std::max(next_frame, now - frame_period) + frame_period;
    }
    if (status_writer_ != nullptr && now >= next_status) {
      PublishStatus();
      next_status = now + std::chrono::duration_cast<Clock::duration>(status_period);
    }
    std::this_thread::sleep_for(poll);
  }
}

void DdsPublisher::PublishJoints(JointSample& sample) {
  // The generated type's sequences point at the sample and the names (not owned: _release
  // false), so that nothing is copied or allocated per message; dds_write serialises them.
  char frame[] = "";
  sensor_msgs_msg_dds__JointState_ msg{};
  msg.header.stamp = StampOf(sample.stamp_ns);
  msg.header.frame_id = frame;
  const auto n = static_cast<std::uint32_t>(num_joints_);
  msg.name = {n, n, name_pointers_.data(), false};
  msg.position = {n, n, sample.position.data(), false};
  msg.velocity = {n, n, sample.velocity.data(), false};
  msg.effort = {0, 0, nullptr, false};
  joints_->Write(&msg);
}

void DdsPublisher::PublishStatus() {
  std::string text;
  try {
    text = status_().dump();
  } catch (const std::exception& e) {
    text = nlohmann::json{{"error", e.what()}}.dump();
  }
  std_msgs_msg_dds__String_ msg{};
  msg.data = text.data();
  status_writer_->Write(&msg);
}

void DdsPublisher::PublishFrame(const FrameSample& sample) {
  char frame[sizeof(app::kPointsFrame)];  // the generated type's frame_id is not const
  std::copy_n(app::kPointsFrame, sizeof(frame), frame);
  geometry_msgs_msg_dds__PointStamped_ msg{};
  msg.header.stamp = StampOf(sample.stamp_ns);
  msg.header.frame_id = frame;
  const auto write = [&](Writer* writer, const std::array<double, 3>& p) {
    if (writer == nullptr || !std::isfinite(p[0] + p[1] + p[2])) return;
    msg.point = {p[0], p[1], p[2]};
    writer->Write(&msg);
  };
  write(ball_.get(), sample.ball);
  for (std::size_t m = 0; m < markers_.size(); ++m) write(markers_[m].get(), sample.markers[m]);
}

nlohmann::json DdsPublisher::Status() const {
  nlohmann::json topics = nlohmann::json::object();
  std::vector<const Writer*> writers{joints_.get(), status_writer_.get(), ball_.get()};
  for (const auto& marker : markers_) writers.push_back(marker.get());
  for (const Writer* writer : writers) {
    if (writer == nullptr) continue;
    topics[writer->endpoint.topic_name()] = {
        {"published", writer->published.load(std::memory_order_relaxed)},
        {"failed", writer->failed.load(std::memory_order_relaxed)},
        {"matched", writer->endpoint.matched()}};
  }
  return {{"domain_id", config_.domain_id},
          {"interface", config_.interface},
          {"topics", std::move(topics)},
          {"joint_samples_dropped", ring_->dropped()},
          {"frame_samples_dropped", frames_->dropped()}};
}

}  // namespace cubreach::daemon
