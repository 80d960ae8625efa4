#pragma once

/// @file
/// The fixed-rate loop that runs the control cycle.

#include <atomic>
#include <cstdint>
#include <functional>

#include "core/config_schema.h"
#include "rt/timing_stats.h"

namespace cubreach::rt {

/// What the loop does when a cycle ends after the next deadline has passed.
enum class OverrunPolicy {
  /// Skip the missed periods and wake at the next deadline still ahead, keeping the phase
  /// (like ros2_control). Each skipped period is counted.
  kSkipMissed,
  /// Start the next cycle at once and re-base the schedule on that late start (like Orocos'
  /// ORO_WAIT_REL): no cycle is lost, the phase shifts by the lateness.
  kRunImmediately,
};

struct LoopConfig {
  double period_s{0.001};  ///< cycle period [s]
  OverrunPolicy overrun_policy{OverrunPolicy::kSkipMissed};
};

/// What the body learns about its cycle.
struct CycleInfo {
  std::uint64_t cycle{0};          ///< 0, 1, 2, … (cycles actually run)
  std::int64_t deadline_ns{0};     ///< when this cycle was due, CLOCK_MONOTONIC
  std::int64_t wake_ns{0};         ///< when it actually woke
  std::int64_t period_ns{0};
  std::int64_t missed_periods{0};  ///< periods skipped just before this cycle (0 normally)
};

/// Runs a body at a fixed period on the calling thread, waking with absolute-time
/// `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` (retried on EINTR), detecting overruns,
/// and recording timing without allocating. The body must itself be real-time safe.
class Loop {
 public:
  using Body = std::function<void(const CycleInfo&)>;

  explicit Loop(const LoopConfig& config);
  Loop(const Loop&) = delete;
  Loop& operator=(const Loop&) = delete;

  /// Runs `body` once per period until Stop() is called or `max_cycles` cycles have run
  /// (0 = no limit). The first cycle is due one period after the call.
  void Run(const Body& body, std::uint64_t max_cycles = 0);

  /// Hard stop, callable from any thread, a signal handler or the body: no further cycle
  /// starts; Run() returns at the latest one period later (at once if called from the body).
  void Stop() { stop_.store(true, std::memory_order_relaxed); }
  bool stop_requested() const { return stop_.load(std::memory_order_relaxed); }

  const TimingStats& stats() const { return stats_; }
  TimingStats& mutable_stats() { return stats_; }
  std::int64_t period_ns() const { return period_ns_; }
  /// Cycles run since construction (readable from any thread).
  std::uint64_t cycles() const { return cycles_.load(std::memory_order_relaxed); }

 private:
  std::int64_t period_ns_;
  OverrunPolicy policy_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> cycles_{0};
  TimingStats stats_;
};

}  // namespace cubreach::rt

namespace cubreach::config {
template <>
struct EnumNames<rt::OverrunPolicy> {
  static constexpr std::array<std::pair<rt::OverrunPolicy, std::string_view>, 2> kNames{{
      {rt::OverrunPolicy::kSkipMissed, "skip_missed"},
      {rt::OverrunPolicy::kRunImmediately, "run_immediately"},
  }};
};
template <>
struct Schema<rt::LoopConfig> {
  static void Describe(Fields<rt::LoopConfig>* f);
};
}  // namespace cubreach::config
