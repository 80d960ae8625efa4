#include "rt/rt_setup.h"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>

#include <cstdio>
#include <thread>

namespace cubreach::rt {
namespace {

// What this process may do, asked of the kernel directly on a thread of its own: whether it
// may take SCHED_FIFO and whether it may pin a thread to CPU 0.
struct Privileges {
  bool fifo{false};
  bool affinity{false};
};
Privileges ProbePrivileges() {
  Privileges p;
  std::thread probe([&p] {
    sched_param param{};
    param.sched_priority = 10;
    p.fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
    cpu_set_t cpus;
    CPU_ZERO(&cpus);
    CPU_SET(0, &cpus);
    p.affinity = pthread_setaffinity_np(pthread_self(), sizeof(cpus), &cpus) == 0;
  });
  probe.join();
  return p;
}

// Whatever the privileges of the machine, every step either succeeds or yields exactly one
// warning, and nothing throws; where the process has the privilege, the step takes effect.
TEST(RtSetup, EachStepSucceedsOrWarnsOnce) {
  const Privileges may = ProbePrivileges();
  std::printf("this process may%s take SCHED_FIFO and may%s set its CPU affinity\n",
              may.fifo ? "" : " not", may.affinity ? "" : " not");
  std::thread t([may] {
    RtConfig config;
    config.lock_memory = false;  // would lock the whole test process
    config.priority = 10;
    config.cpu_affinity = {0};
    const RtSetupReport report = ApplyRealtimeSettings(config);
    int expected_warnings = 0;
    expected_warnings += report.fifo_scheduling ? 0 : 1;
    expected_warnings += report.affinity_set ? 0 : 1;
    EXPECT_EQ(static_cast<int>(report.warnings.size()), expected_warnings);
    EXPECT_TRUE(report.stack_prefaulted);
    EXPECT_EQ(report.fifo_scheduling, may.fifo) << "SCHED_FIFO, which this process may take";
    EXPECT_EQ(report.affinity_set, may.affinity) << "CPU affinity, which this process may set";
    if (report.fifo_scheduling) {
      int policy = 0;
      sched_param param{};
      pthread_getschedparam(pthread_self(), &policy, &param);
      EXPECT_EQ(policy, SCHED_FIFO);
      EXPECT_EQ(param.sched_priority, 10);
    }
    if (report.affinity_set) {
      EXPECT_EQ(sched_getcpu(), 0);
      cpu_set_t cpus;
      CPU_ZERO(&cpus);
      ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(cpus), &cpus), 0);
      EXPECT_EQ(CPU_COUNT(&cpus), 1);
      EXPECT_TRUE(CPU_ISSET(0, &cpus));
    }
  });
  t.join();
}

TEST(RtSetup, ANonexistentCpuIsAWarningNotACrash) {
  std::thread t([] {
    RtConfig config;
    config.lock_memory = false;
    config.prefault_heap_bytes = 0;
    config.cpu_affinity = {1000};
    const RtSetupReport report = ApplyRealtimeSettings(config);
    EXPECT_FALSE(report.affinity_set);
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_NE(report.warnings[0].find("CPU 1000 does not exist"), std::string::npos);
  });
  t.join();
}

}  // namespace
}  // namespace cubreach::rt
