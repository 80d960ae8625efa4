#pragma once

// Timing helpers for the anfis benchmarks: median of repeated runs, printed beside an anchor.

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

namespace cubreach::anfis::bench {

inline double ThreadCpuNs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e9 * static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec);
}

/// Median over `repeats` runs of fn() (which performs `per_run` operations), in ns per operation
/// of this thread's CPU time: time the thread spent preempted on a shared machine is not
/// counted, so ours and the anchor are compared on the same footing.
template <typename Fn>
double NsPerOp(int repeats, long per_run, Fn&& fn) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const double start = ThreadCpuNs();
    fn();
    t.push_back((ThreadCpuNs() - start) / static_cast<double>(per_run));
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

inline void PrintRow(const char* what, double ours_ns, double anchor_ns, double goal_ratio) {
  const double ratio = anchor_ns / ours_ns;
  std::printf("  %-44s %10.1f ns %12.1f ns %9.1fx   (goal >= %gx: %s)\n", what, ours_ns, anchor_ns,
              ratio, goal_ratio, ratio >= goal_ratio ? "met" : "NOT met");
}

}  // namespace cubreach::anfis::bench
