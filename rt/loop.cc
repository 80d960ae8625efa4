#include "rt/loop.h"

#include <time.h>

#include <cerrno>
#include <cmath>
#include <stdexcept>

#include "rt/clock.h"

namespace cubreach::rt {

namespace {
void SleepUntil(std::int64_t deadline_ns) {
  const timespec deadline = ToTimespec(deadline_ns);
  // clock_nanosleep returns the error number instead of setting errno.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {
  }
}
}  // namespace

Loop::Loop(const LoopConfig& config)
    : period_ns_(static_cast<std::int64_t>(std::llround(config.period_s * 1e9))),
      policy_(config.overrun_policy) {
  if (period_ns_ <= 0) throw std::invalid_argument("rt::Loop: the period must be positive");
}

void Loop::Run(const Body& body, std::uint64_t max_cycles) {
  std::int64_t deadline = MonotonicNanos() + period_ns_;
  std::int64_t missed = 0;
  for (std::uint64_t n = 0; max_cycles == 0 || n < max_cycles; ++n) {
    SleepUntil(deadline);
    if (stop_requested()) break;
    const std::int64_t wake = MonotonicNanos();
    const CycleInfo info{n, deadline, wake, period_ns_, missed};
    body(info);
    const std::int64_t end = MonotonicNanos();
    stats_.RecordCycle(wake - deadline, end - wake);
    cycles_.store(n + 1, std::memory_order_relaxed);
    if (stop_requested()) break;

    std::int64_t next = deadline + period_ns_;
    missed = 0;
    if (end > next) {
      // Deadlines that have already passed, counting `next` itself.
      const std::int64_t passed = (end - deadline) / period_ns_;
      if (policy_ == OverrunPolicy::kSkipMissed) {
        missed = passed;
        next = deadline + (passed + 1) * period_ns_;
      } else {
        missed = passed;
        next = end;
      }
      stats_.RecordOverrun(missed);
    }
    deadline = next;
  }
}

}  // namespace cubreach::rt

namespace cubreach::config {
void Schema<rt::LoopConfig>::Describe(Fields<rt::LoopConfig>* f) {
  f->Add("period_s", &rt::LoopConfig::period_s, "Control cycle period [s]", Range{1e-5, 1.0});
  f->Add("overrun_policy", &rt::LoopConfig::overrun_policy,
         "After a late cycle: skip the missed periods and keep the phase, or run the next "
         "cycle at once and re-base the schedule");
}
}  // namespace cubreach::config
