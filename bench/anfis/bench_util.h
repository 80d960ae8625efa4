#pragma once

// Timing helpers for the anfis benchmarks: median of repeated runs, printed beside an anchor.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

namespace cubreach::anfis::bench {

/// Median over `repeats` runs of fn() (which performs `per_run` operations), in ns per operation.
template <typename Fn>
double NsPerOp(int repeats, long per_run, Fn&& fn) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    fn();
    const auto stop = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::nano>(stop - start).count() /
                static_cast<double>(per_run));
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
