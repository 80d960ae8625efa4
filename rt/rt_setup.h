#pragma once

/// @file
/// Real-time set-up of the process and of the loop thread. Each step the OS refuses (no
/// privilege, no such CPU) degrades with one clear warning instead of failing.

#include <cstddef>
#include <string>
#include <vector>

#include "core/config_schema.h"

namespace cubreach::rt {

struct RtConfig {
  bool lock_memory{true};                      ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_stack_bytes{256 * 1024};  ///< stack touched before the loop starts
  std::size_t prefault_heap_bytes{8 * 1024 * 1024};  ///< heap touched and kept (mallopt)
  int priority{0};                 ///< SCHED_FIFO priority 1–99 for the loop; 0 = SCHED_OTHER
  std::vector<int> cpu_affinity{};  ///< CPUs the loop may run on; empty = any
};

/// What ApplyRealtimeSettings achieved.
struct RtSetupReport {
  bool memory_locked{false};
  bool stack_prefaulted{false};
  bool heap_prefaulted{false};
  bool fifo_scheduling{false};
  bool affinity_set{false};
  /// One sentence per refused step, saying what it means and how to allow it.
  std::vector<std::string> warnings;
};

/// Applies `config` to the process (memory) and to the calling thread (scheduling,
/// affinity), logs one warning per step the OS refused, and never throws for a refusal.
RtSetupReport ApplyRealtimeSettings(const RtConfig& config);

/// Touches `bytes` of stack so that its pages are resident before the loop starts.
void PrefaultStack(std::size_t bytes);

}  // namespace cubreach::rt

namespace cubreach::config {
template <>
struct Schema<rt::RtConfig> {
  static void Describe(Fields<rt::RtConfig>* f);
};
}  // namespace cubreach::config
