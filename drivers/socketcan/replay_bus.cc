#include "drivers/socketcan/replay_bus.h"

#include <time.h>

#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "drivers/socketcan/error_frame.h"
#include "rt/clock.h"

namespace cubreach::socketcan {

ReplayBus::ReplayBus(const ReplayOptions& options) : options_(options) {
  if (!(options_.rate > 0.0)) {
    throw std::runtime_error(fmt::format("replay rate must be > 0, got {}", options_.rate));
  }
  for (LoggedFrame& logged : ReadCandumpLog(options_.log)) {
    if (options_.interface.empty() || logged.iface == options_.interface) {
      frames_.push_back(logged.frame);
    }
  }
  if (frames_.empty()) {
    throw std::runtime_error(fmt::format("{}: no frames{} to replay", options_.log.string(),
                                         options_.interface.empty()
                                             ? std::string()
                                             : " on interface " + options_.interface));
  }
  name_ = "replay:" + options_.log.filename().string();
}

std::int64_t ReplayBus::DueNs(std::size_t index) const {
  const double offset = static_cast<double>(frames_[index].stamp_ns - frames_.front().stamp_ns);
  return start_ns_ + static_cast<std::int64_t>(offset / options_.rate);
}

SendResult ReplayBus::Send(const Frame&) {
  ++discarded_;
  return SendResult::kSent;
}

std::size_t ReplayBus::Receive(std::span<Frame> out) {
  const std::int64_t now = rt::MonotonicNanos();
  if (start_ns_ < 0) start_ns_ = now;
  const std::int64_t realtime_now = rt::RealtimeNanos();
  std::size_t n = 0;
  while (n < out.size()) {
    if (next_ == frames_.size()) {
      if (!options_.loop) break;
      next_ = 0;
      start_ns_ = now;
    }
    const std::int64_t due = DueNs(next_);
    if (due > now) break;
    out[n] = frames_[next_++];
    out[n].stamp_ns = realtime_now - (now - due);
    CountReceived(out[n], &state_, &stats_);
    ++n;
  }
  return n;
}

bool ReplayBus::WaitReadable(std::int64_t timeout_ns) {
  const std::int64_t now = rt::MonotonicNanos();
  if (start_ns_ < 0) start_ns_ = now;
  if (next_ == frames_.size() && !options_.loop) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(timeout_ns));
    return false;
  }
  const std::int64_t due = next_ == frames_.size() ? now : DueNs(next_);
  if (due <= now) return true;
  if (due - now > timeout_ns) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(timeout_ns));
    return false;
  }
  std::this_thread::sleep_for(std::chrono::nanoseconds(due - now));
  return true;
}

}  // namespace cubreach::socketcan
