#include "rt/rt_setup.h"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <memory>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace cubreach::rt {

namespace {
std::string ErrorText(int error) { return std::strerror(error); }
}  // namespace

// Not inlined, so that the buffer really lives on this frame's stack.
[[gnu::noinline]] void PrefaultStack(std::size_t bytes) {
  auto* buffer = static_cast<volatile unsigned char*>(alloca(bytes));
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  for (std::size_t i = 0; i < bytes; i += page) buffer[i] = 0;
}

RtSetupReport ApplyRealtimeSettings(const RtConfig& config) {
  RtSetupReport report;

  if (config.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      report.memory_locked = true;
    } else {
      report.warnings.push_back(fmt::format(
          "memory not locked (mlockall: {}): page faults may delay the loop; allow it with "
          "CAP_IPC_LOCK or 'memlock unlimited' in /etc/security/limits.d",
          ErrorText(errno)));
    }
  }

  if (config.prefault_heap_bytes > 0) {
    // Keep freed memory in the process so that it is not faulted in again later.
    mallopt(M_TRIM_THRESHOLD, -1);
    mallopt(M_MMAP_MAX, 0);
    std::unique_ptr<unsigned char[]> heap(new (std::nothrow) unsigned char[config.prefault_heap_bytes]);
    if (heap) {
      const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
      auto* touch = static_cast<volatile unsigned char*>(heap.get());
      for (std::size_t i = 0; i < config.prefault_heap_bytes; i += page) touch[i] = 1;
      report.heap_prefaulted = true;
    } else {
      report.warnings.push_back("heap not prefaulted: allocation refused");
    }
  }

  if (config.prefault_stack_bytes > 0) {
    PrefaultStack(config.prefault_stack_bytes);
    report.stack_prefaulted = true;
  }

  // Normal threads get 50 us of timer slack by default, which would show as wake-up latency.
  prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);

  if (config.priority > 0) {
    sched_param param{};
    param.sched_priority = config.priority;
    const int error = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (error == 0) {
      report.fifo_scheduling = true;
    } else {
      report.warnings.push_back(fmt::format(
          "SCHED_FIFO priority {} refused ({}): the loop runs with normal scheduling and "
          "its latency depends on the machine's load; allow it with CAP_SYS_NICE or "
          "'rtprio {}' in /etc/security/limits.d",
          config.priority, ErrorText(error), config.priority));
    }
  }

  if (!config.cpu_affinity.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    const long cpus = sysconf(_SC_NPROCESSORS_CONF);
    bool valid = true;
    for (int cpu : config.cpu_affinity) {
      if (cpu < 0 || cpu >= cpus || cpu >= CPU_SETSIZE) {
        valid = false;
        report.warnings.push_back(fmt::format(
            "CPU affinity not set: CPU {} does not exist (this machine has {})", cpu, cpus));
        break;
      }
      CPU_SET(cpu, &set);
    }
    if (valid) {
      const int error = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
      if (error == 0) {
        report.affinity_set = true;
      } else {
        report.warnings.push_back(
            fmt::format("CPU affinity not set ({}): the loop may migrate between CPUs",
                        ErrorText(error)));
      }
    }
  }

  for (const std::string& warning : report.warnings) spdlog::warn("real-time set-up: {}", warning);
  return report;
}

}  // namespace cubreach::rt

namespace cubreach::config {
void Schema<rt::RtConfig>::Describe(Fields<rt::RtConfig>* f) {
  f->Add("lock_memory", &rt::RtConfig::lock_memory,
         "Lock all current and future memory (mlockall)");
  f->Add("prefault_stack_bytes", &rt::RtConfig::prefault_stack_bytes,
         "Stack touched before the loop starts [bytes]", Range<std::size_t>{0, 64u << 20});
  f->Add("prefault_heap_bytes", &rt::RtConfig::prefault_heap_bytes,
         "Heap touched and kept in the process before the loop starts [bytes]",
         Range<std::size_t>{0, 1u << 30});
  f->Add("priority", &rt::RtConfig::priority,
         "SCHED_FIFO priority of the loop thread (1-99); 0 keeps normal scheduling",
         Range{0, 99});
  f->Add("cpu_affinity", &rt::RtConfig::cpu_affinity,
         "CPUs the loop thread may run on (empty: any)", EachInRange{0, CPU_SETSIZE - 1},
         [](const std::vector<int>& cpus) -> std::optional<std::string> {
           // A CPU set holds CPU_SETSIZE CPUs: a longer list can only repeat one.
           if (cpus.size() <= CPU_SETSIZE) return std::nullopt;
           return fmt::format("expected at most {} CPUs (CPU_SETSIZE), got a list of {}",
                              CPU_SETSIZE, cpus.size());
         });
}
}  // namespace cubreach::config
