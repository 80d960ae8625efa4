// bench/rt_jitter: wake-up latency of rt::Loop side by side with cyclictest (rt-tests), in the
// same run: both measure at the same interval and SCHED_FIFO priority (SCHED_OTHER for -p 0)
// over the same seconds, so that they see the same machine load. Prints both distributions and
// the ratio of our p99 and max to cyclictest's (goal: p99 ratio <= 1.5).

#include <algorithm>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "bench/rt/cyclictest.h"
#include "rt/loop.h"
#include "rt/rt_setup.h"
#include "rt/timing_stats.h"

namespace {

using cubreach::bench::Distribution;
using cubreach::rt::HistogramPercentile;

void PrintRow(const std::string& name, const Distribution& d) {
  fmt::print("{:<22} {:>9} {:>8.1f} {:>8.1f} {:>6.0f} {:>6.0f} {:>7.0f} {:>8.1f}\n", name, d.count(),
             d.min_us, d.mean_us, HistogramPercentile(d.bins, 0.5), HistogramPercentile(d.bins, 0.99),
             HistogramPercentile(d.bins, 0.999), d.max_us);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Wake-up latency of cubreach's rt::Loop beside cyclictest, in the same run"};
  int seconds = 30;
  int interval_us = 1000;
  int priority = 80;
  int cpu_ours = -1;
  int cpu_cyclictest = -1;
  bool sequential = false;
  app.add_option("-s,--seconds", seconds, "Duration of each measurement [s]")->check(CLI::Range(1, 86400));
  app.add_option("-i,--interval-us", interval_us, "Loop period [µs]")->check(CLI::Range(50, 1000000));
  app.add_option("-p,--priority", priority, "SCHED_FIFO priority of both")->check(CLI::Range(0, 99));
  app.add_option("--cpu", cpu_ours, "Pin our loop to this CPU (-1: no pinning)");
  app.add_option("--cpu-cyclictest", cpu_cyclictest, "Pin cyclictest to this CPU (-1: no pinning)");
  app.add_flag("--sequential", sequential, "Run cyclictest after our loop instead of at the same time");
  CLI11_PARSE(app, argc, argv);

  constexpr std::size_t kBins = cubreach::rt::MicrosHistogram::kBins + 1;
  cubreach::rt::Loop loop(cubreach::rt::LoopConfig{.period_s = interval_us * 1e-6});
  const auto cycles = static_cast<std::uint64_t>(seconds) * 1'000'000ULL / static_cast<std::uint64_t>(interval_us);
  cubreach::rt::RtSetupReport setup;

  auto run_ours = [&] {
    cubreach::rt::RtConfig rt;
    rt.priority = priority;
    if (cpu_ours >= 0) rt.cpu_affinity = {cpu_ours};
    setup = cubreach::rt::ApplyRealtimeSettings(rt);
    volatile double sink = 0.0;
    loop.Run([&](const cubreach::rt::CycleInfo& c) { sink = sink + static_cast<double>(c.cycle); }, cycles);
  };

  cubreach::bench::CyclictestOptions cyclictest;
  cyclictest.seconds = seconds;
  cyclictest.interval_us = interval_us;
  cyclictest.priority = priority;
  cyclictest.bins = kBins;
  if (cpu_cyclictest >= 0) cyclictest.cpus = {cpu_cyclictest};
  cubreach::bench::CyclictestResult theirs_run;
  fmt::print("rt_jitter: {} s at {} µs, {}, {}\n", seconds, interval_us,
             priority > 0 ? fmt::format("SCHED_FIFO priority {}", priority)
                          : std::string("SCHED_OTHER (priority 0)"),
             sequential ? "one after the other" : "both at the same time");
  if (sequential) {
    std::thread ours(run_ours);
    ours.join();
    theirs_run = cubreach::bench::RunCyclictest(cyclictest);
  } else {
    std::thread ours(run_ours);
    theirs_run = cubreach::bench::RunCyclictest(cyclictest);
    ours.join();
  }

  const Distribution& theirs = theirs_run.latency;
  const std::string& cyclictest_command = theirs_run.command_line;
  Distribution mine;
  mine.bins = loop.stats().wake_latency().Bins();
  const auto summary = loop.stats().Take();
  mine.min_us = summary.wake_latency.min_us;
  mine.mean_us = summary.wake_latency.mean_us;
  mine.max_us = summary.wake_latency.max_us;

  fmt::print("anchor: {}\n", cyclictest_command);
  fmt::print(
      "ours:   rt::Loop (clock_nanosleep TIMER_ABSTIME), SCHED_FIFO {}, memory locked {}\n\n",
      setup.fifo_scheduling ? "yes"
      : priority > 0        ? "REFUSED"
                            : "not asked",
      setup.memory_locked ? "yes" : "no");
  fmt::print("wake-up latency [µs]\n");
  fmt::print("{:<22} {:>9} {:>8} {:>8} {:>6} {:>6} {:>7} {:>8}\n", "", "samples", "min", "mean", "p50", "p99",
             "p99.9", "max");
  PrintRow("cubreach rt::Loop", mine);
  PrintRow("cyclictest", theirs);
  const double p99_ratio = HistogramPercentile(mine.bins, 0.99) / std::max(1.0, HistogramPercentile(theirs.bins, 0.99));
  const double max_ratio = mine.max_us / std::max(1.0, theirs.max_us);
  fmt::print("{:<22} {:>9} {:>8} {:>8.2f} {:>6.2f} {:>6.2f} {:>7.2f} {:>8.2f}\n", "ratio ours/cyclictest", "", "",
             mine.mean_us / std::max(1.0, theirs.mean_us),
             HistogramPercentile(mine.bins, 0.5) / std::max(1.0, HistogramPercentile(theirs.bins, 0.5)), p99_ratio,
             HistogramPercentile(mine.bins, 0.999) / std::max(1.0, HistogramPercentile(theirs.bins, 0.999)),
             max_ratio);
  fmt::print("overruns: {} (missed periods {})\n\n", summary.overruns, summary.missed_periods);

  // The two histograms side by side, in bands.
  fmt::print("histogram (samples per latency band)\n{:>14} {:>12} {:>12}\n", "band [µs]", "rt::Loop", "cyclictest");
  const std::vector<std::size_t> edges = {0, 5, 10, 20, 30, 40, 50, 75, 100, 150, 200, 300, 500, 1000, 2000, 5000, kBins - 1, kBins};
  for (std::size_t e = 0; e + 1 < edges.size(); ++e) {
    std::uint64_t a = 0, b = 0;
    for (std::size_t i = edges[e]; i < edges[e + 1]; ++i) {
      a += mine.bins[i];
      b += theirs.bins[i];
    }
    if (a == 0 && b == 0) continue;
    const std::string band = edges[e + 1] == kBins ? fmt::format(">= {}", edges[e]) : fmt::format("{}-{}", edges[e], edges[e + 1]);
    fmt::print("{:>14} {:>12} {:>12}\n", band, a, b);
  }
  fmt::print("\np99 ratio {:.2f} (goal <= 1.5): {}\n", p99_ratio, p99_ratio <= 1.5 ? "met" : "NOT met");
  return 0;
}
