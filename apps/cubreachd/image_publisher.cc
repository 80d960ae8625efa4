#include "apps/cubreachd/image_publisher.h"

#include <pthread.h>

#include <cmath>

#include "rt/clock.h"

namespace cubreach::daemon {
namespace {
dds_camera::DdsFramePublisherOptions Options() {
  dds_camera::DdsFramePublisherOptions o;
  o.max_rate_hz = 0;  // the rate is kept by Offer, before any copy
  return o;
}
}  // namespace

DdsImagePublisher::DdsImagePublisher(const dds::Participant& participant, double max_rate_hz,
                                     std::function<std::int64_t()> robot_now_ns)
    : publisher_(participant, Options()),
      period_ns_(static_cast<std::int64_t>(std::llround(1e9 / max_rate_hz))),
      robot_now_ns_(std::move(robot_now_ns)) {}

DdsImagePublisher::~DdsImagePublisher() {
  Stop();
}

void DdsImagePublisher::Start() {
  if (thread_.joinable()) return;
  {
    const std::lock_guard lock(mutex_);
    stop_ = false;
  }
  thread_ = std::thread([this] { Run(); });
}

void DdsImagePublisher::Stop() {
  {
    const std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void DdsImagePublisher::Offer(const hal::StereoFrame& frame) {
  // Due: at most the rate on average, a pair up to half a period early taken (a camera at
  // exactly the rate is not thinned by its jitter).
  const std::int64_t now = rt::MonotonicNanos();
  if (now < next_due_ns_ - period_ns_ / 2) return;
  next_due_ns_ = std::max(next_due_ns_, now - period_ns_) + period_ns_;
  offered_.fetch_add(1, std::memory_order_relaxed);
  {
    const std::lock_guard lock(mutex_);
    if (has_pending_) replaced_.fetch_add(1, std::memory_order_relaxed);
    frame.left.copyTo(pending_.left);  // into the mailbox's buffers once they exist
    frame.right.copyTo(pending_.right);
    pending_.left_capture_ns = frame.left_capture_ns;
    pending_.right_capture_ns = frame.right_capture_ns;
    pending_.sequence = frame.sequence;
    pending_to_wall_ns_ = rt::RealtimeNanos() - robot_now_ns_();
    has_pending_ = true;
  }
  wake_.notify_one();
}

void DdsImagePublisher::Run() {
  pthread_setname_np(pthread_self(), "cubreachd-img");
  hal::StereoFrame frame;
  std::int64_t to_wall_ns = 0;
  while (true) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stop_ || has_pending_; });
      if (stop_) return;
      std::swap(frame, pending_);  // the buffers go back and forth: no allocation
      to_wall_ns = pending_to_wall_ns_;
      has_pending_ = false;
    }
    publisher_.Publish(frame, to_wall_ns);
  }
}

nlohmann::json DdsImagePublisher::Status() const {
  return {
      {"topics", {publisher_.topic_name(hal::Eye::kLeft), publisher_.topic_name(hal::Eye::kRight)}},
      {"offered", offered_.load(std::memory_order_relaxed)},
      {"published", publisher_.published()},
      {"replaced", replaced_.load(std::memory_order_relaxed)},
      {"failed", publisher_.failed()},
      {"matched", publisher_.matched()}};
}

}  // namespace cubreach::daemon
