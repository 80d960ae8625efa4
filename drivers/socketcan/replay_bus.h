#pragma once

/// @file
/// A Bus that plays a recorded candump log back in real time: each frame becomes receivable
/// when as much time has passed since the start as separated it from the log's first frame
/// (scaled by `rate`), stamped with the replay time. What is sent is counted and discarded.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "drivers/socketcan/bus.h"
#include "drivers/socketcan/candump_log.h"

namespace cubreach::socketcan {

struct ReplayOptions {
  std::filesystem::path log{};
  std::string interface {};  ///< play only the lines of this interface ("" = all)
  double rate{1.0};          ///< 2 = twice as fast
  bool loop{false};          ///< start again after the last frame
};

/// Not copyable. Single-threaded like the other buses.
class ReplayBus final : public Bus {
 public:
  /// Reads the whole log (throws std::runtime_error with file:line:column on a bad line, or
  /// when no frame is left after the interface filter). The clock starts at the first Receive.
  explicit ReplayBus(const ReplayOptions& options);

  const std::string& name() const override { return name_; }
  SendResult Send(const Frame& frame) override;
  std::size_t Flush() override { return 0; }
  std::size_t Receive(std::span<Frame> out) override;
  bool WaitReadable(std::int64_t timeout_ns) override;
  BusStats stats() const override { return stats_; }
  BusState state() const override { return state_; }

  std::size_t size() const { return frames_.size(); }
  bool finished() const { return !options_.loop && next_ == frames_.size(); }
  /// Frames passed to Send (discarded).
  std::uint64_t discarded_sends() const { return discarded_; }

 private:
  std::int64_t DueNs(std::size_t index) const;

  ReplayOptions options_;
  std::string name_;
  std::vector<Frame> frames_;
  std::size_t next_{0};
  std::int64_t start_ns_{-1};  // CLOCK_MONOTONIC when the replay (or this lap) started
  BusStats stats_{};
  BusState state_{};
  std::uint64_t discarded_{0};
};

}  // namespace cubreach::socketcan
