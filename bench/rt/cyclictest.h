#pragma once

/// @file
/// cyclictest (Debian's rt-tests) as the anchor of the latency benchmarks: runs it with one
/// measuring thread and reads its histogram, so that a benchmark can print our wake-up latency
/// beside cyclictest's from the same run (bench/rt/rt_jitter, bench/daemon/daemon_bench).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cubreach::bench {

/// A latency distribution in 1 µs bins (the last bin counts everything beyond), with the
/// exact min, mean and max beside it.
struct Distribution {
  std::vector<std::uint64_t> bins;
  double min_us{0}, mean_us{0}, max_us{0};
  std::uint64_t count() const;
  /// Percentile q in [0, 1] as the upper edge of its bin [µs] (rt::HistogramPercentile).
  double Percentile(double q) const;
};

struct CyclictestOptions {
  int seconds{30};
  int interval_us{1000};
  /// SCHED_FIFO priority 1–99; 0 = SCHED_OTHER (cyclictest itself would default to FIFO 2).
  int priority{0};
  std::size_t bins{20'001};  ///< histogram bins of 1 µs, the last one = overflow
  std::vector<int> cpus{};   ///< pin the measuring thread to these CPUs (-a); empty = none
};

/// The distribution, and the command line that measured it.
struct CyclictestResult {
  Distribution latency;
  std::string command_line;
};

/// Runs cyclictest for options.seconds (blocking) and parses its histogram (-h). Throws
/// std::runtime_error when cyclictest is missing or fails.
CyclictestResult RunCyclictest(const CyclictestOptions& options);

}  // namespace cubreach::bench
