#pragma once

/// @file
/// Recording CAN traffic in candump's log format while a real-time thread owns the bus: the
/// owner pushes frames into a lock-free ring (no allocation, no I/O, no formatting) and a
/// writer thread formats and appends them. The log is written as `<path>.part` and renamed to
/// `<path>` when the recorder closes, so a finished log is never seen half-written.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "drivers/socketcan/bus.h"
#include "rt/spsc_ring.h"

namespace cubreach::socketcan {

/// Not copyable. Record() is called by one thread (the bus owner); Close() by any other.
class CandumpRecorder {
 public:
  /// Opens `<path>.part` and starts the writer; `iface` is the interface name written on each
  /// line. Throws std::system_error naming the path when it cannot be created.
  CandumpRecorder(std::filesystem::path path, std::string iface);
  ~CandumpRecorder();
  CandumpRecorder(const CandumpRecorder&) = delete;
  CandumpRecorder& operator=(const CandumpRecorder&) = delete;

  /// Queues a frame for the log (stamp_ns must be set). Real-time safe; returns false, and
  /// counts a drop, when the writer is behind by the whole ring.
  bool Record(const Frame& frame) { return ring_->TryPush(frame); }

  /// Writes what is queued, syncs, and renames the log into place. Idempotent.
  void Close();

  const std::filesystem::path& path() const { return path_; }
  std::uint64_t written() const { return written_.load(std::memory_order_relaxed); }
  std::uint64_t dropped() const { return ring_->dropped(); }

 private:
  void WriterLoop();
  std::size_t DrainOnce();

  std::filesystem::path path_;
  std::filesystem::path partial_;
  std::string iface_;
  std::FILE* file_{nullptr};
  std::unique_ptr<rt::SpscRing<Frame, 16384>> ring_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> written_{0};
  std::thread writer_;
  bool closed_{false};
};

/// A Bus that forwards to another and records every frame received and sent (with the time it
/// was sent) into a CandumpRecorder. Same threading as the inner bus.
class RecordingBus final : public Bus {
 public:
  RecordingBus(Bus* inner, CandumpRecorder* recorder) : inner_(inner), recorder_(recorder) {}
  const std::string& name() const override { return inner_->name(); }
  SendResult Send(const Frame& frame) override;
  BatchResult SendBatch(std::span<const Frame> frames) override;
  std::size_t Flush() override { return inner_->Flush(); }
  std::size_t Receive(std::span<Frame> out) override;
  bool WaitReadable(std::int64_t timeout_ns) override { return inner_->WaitReadable(timeout_ns); }
  BusStats stats() const override { return inner_->stats(); }
  BusState state() const override { return inner_->state(); }

 private:
  Bus* inner_;
  CandumpRecorder* recorder_;
};

}  // namespace cubreach::socketcan
