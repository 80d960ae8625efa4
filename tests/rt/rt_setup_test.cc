#include "rt/rt_setup.h"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>

#include <thread>

namespace cubreach::rt {
namespace {

// Whatever the privileges of the machine, every step either succeeds or yields exactly one
// warning, and nothing throws.
TEST(RtSetup, EachStepSucceedsOrWarnsOnce) {
  std::thread t([] {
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
    if (report.fifo_scheduling) {
      int policy = 0;
      sched_param param{};
      pthread_getschedparam(pthread_self(), &policy, &param);
      EXPECT_EQ(policy, SCHED_FIFO);
      EXPECT_EQ(param.sched_priority, 10);
    }
    if (report.affinity_set) {
      EXPECT_EQ(sched_getcpu(), 0);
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
