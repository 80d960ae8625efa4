// The daemon's fault monitor: every cause trips in the cycle it appears, the fault latches
// until Reset, and Check never allocates.

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "control/safety/fault_monitor.h"
#include "core/config_schema.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Two groups as the daemon has them, healthy, a vision frame 10 ms old while reaching, and a
// finite model output.
struct Rig {
  std::vector<std::string> names{"right_arm", "head"};
  std::vector<hal::JointState> joints;
  std::vector<double> model_output{120.0, 80.5, -3.0, 0.25};
  FaultMonitorConfig config;
  FaultMonitor monitor;

  Rig() {
    joints.resize(2);
    joints[0].Resize(7);
    joints[1].Resize(6);
    config.max_vision_age_s = 0.05;
    config.overrun_streak = 4;
    config.model_output_bound = 5000.0;
    monitor.Configure(config, names);
  }
  FaultMonitorInputs Inputs() const {
    FaultMonitorInputs in;
    in.joints = joints;
    in.vision_required = true;
    in.vision_age_s = 0.01;
    in.model_output = model_output;
    in.overrun = false;
    return in;
  }
};

TEST(FaultMonitor, HealthyCyclesStayOk) {
  Rig rig;
  for (std::uint64_t c = 0; c < 100; ++c) EXPECT_FALSE(rig.monitor.Check(c, rig.Inputs())) << c;
  EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kNone);
  EXPECT_EQ(rig.monitor.fault().text(), "");
}

TEST(FaultMonitor, EachJointFaultFlagTripsInItsCycleAndNamesTheJoint) {
  const std::pair<hal::FaultMask, std::string> cases[] = {
      {hal::kFaultSilent, "silent"},
      {hal::kFaultDevice, "device fault"},
      {hal::kFaultBusOff, "bus-off"},
      {hal::kFaultLimit, "beyond limits"},
      {hal::kFaultCommunication, "commands not delivered"},
      {hal::kFaultSilent | hal::kFaultBusOff, "silent, bus-off"},
  };
  for (const auto& [mask, words] : cases) {
    Rig rig;
    for (std::uint64_t c = 0; c < 10; ++c) ASSERT_FALSE(rig.monitor.Check(c, rig.Inputs()));
    rig.joints[0].faults[3] = mask;
    EXPECT_TRUE(rig.monitor.Check(10, rig.Inputs())) << words;
    const FaultRecord& f = rig.monitor.fault();
    EXPECT_EQ(f.cause, FaultCause::kJointFault);
    EXPECT_EQ(f.cycle, 10u);
    EXPECT_EQ(f.group, 0);
    EXPECT_EQ(f.joint, 3);
    EXPECT_EQ(f.mask, mask);
    EXPECT_EQ(f.text(), "right_arm joint 3: " + words);
  }
}

TEST(FaultMonitor, JointFaultInTheSecondGroupNamesThatGroup) {
  Rig rig;
  rig.joints[1].faults[5] = hal::kFaultBusOff;
  EXPECT_TRUE(rig.monitor.Check(0, rig.Inputs()));
  EXPECT_EQ(rig.monitor.fault().text(), "head joint 5: bus-off");
  // A group without a configured name is numbered.
  FaultMonitor unnamed(rig.config);
  EXPECT_TRUE(unnamed.Check(0, rig.Inputs()));
  EXPECT_EQ(unnamed.fault().text(), "group 1 joint 5: bus-off");
}

TEST(FaultMonitor, FaultLatchesAfterTheCauseClearsUntilReset) {
  Rig rig;
  rig.joints[0].faults[0] = hal::kFaultSilent;
  FaultMonitorInputs at_five = rig.Inputs();
  at_five.now_ns = 5'000'123;
  ASSERT_TRUE(rig.monitor.Check(5, at_five));
  rig.joints[0].faults[0] = hal::kNoFault;  // the board speaks again
  for (std::uint64_t c = 6; c < 50; ++c) {
    FaultMonitorInputs later = rig.Inputs();
    later.now_ns = static_cast<std::int64_t>(c) * 1'000'000;
    EXPECT_TRUE(rig.monitor.Check(c, later)) << c;
  }
  EXPECT_EQ(rig.monitor.fault().time_ns, 5'000'123) << "the tripping cycle's wake-up is kept";
  // The first cause stays the one shown, even when another appears later.
  rig.model_output[0] = kNaN;
  EXPECT_TRUE(rig.monitor.Check(50, rig.Inputs()));
  EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kJointFault);
  EXPECT_EQ(rig.monitor.fault().cycle, 5u);

  rig.model_output[0] = 1.0;
  rig.monitor.Reset();
  EXPECT_FALSE(rig.monitor.faulted());
  EXPECT_EQ(rig.monitor.fault().text(), "");
  EXPECT_FALSE(rig.monitor.Check(51, rig.Inputs()));
}

TEST(FaultMonitor, TheFaultKeepsTheLastCycleThatFoundNone) {
  Rig rig;
  for (std::uint64_t c = 1; c <= 3; ++c) {
    FaultMonitorInputs clear = rig.Inputs();
    clear.now_ns = static_cast<std::int64_t>(c) * 5'000'000;
    ASSERT_FALSE(rig.monitor.Check(c, clear));
  }
  // A stall: the next cycle wakes 100 ms later and finds the fault.
  rig.joints[0].faults[0] = hal::kFaultSilent;
  FaultMonitorInputs late = rig.Inputs();
  late.now_ns = 115'000'000;
  ASSERT_TRUE(rig.monitor.Check(4, late));
  EXPECT_EQ(rig.monitor.fault().time_ns, 115'000'000);
  EXPECT_EQ(rig.monitor.fault().previous_cycle_ns, 15'000'000);
  rig.monitor.Reset();
  EXPECT_TRUE(rig.monitor.Check(5, late));
  EXPECT_EQ(rig.monitor.fault().previous_cycle_ns, 0) << "no clear cycle since the reset";
}

TEST(FaultMonitor, ResetWhileTheCausePersistsTripsAgainAtTheNextCheck) {
  Rig rig;
  rig.joints[0].faults[2] = hal::kFaultDevice;
  ASSERT_TRUE(rig.monitor.Check(1, rig.Inputs()));
  rig.monitor.Reset();
  EXPECT_TRUE(rig.monitor.Check(2, rig.Inputs()));
  EXPECT_EQ(rig.monitor.fault().cycle, 2u);
}

TEST(FaultMonitor, NanInfiniteOrOutOfRangeModelOutputTrips) {
  const std::pair<double, std::string> cases[] = {
      {kNaN, "model output 2 is nan"},
      {kInf, "model output 2 is inf"},
      {-kInf, "model output 2 is -inf"},
      {5000.5, "model output 2 is 5000.500, beyond +/-5000.000"},
      {-6000.0, "model output 2 is -6000.000, beyond +/-5000.000"},
  };
  for (const auto& [value, text] : cases) {
    Rig rig;
    ASSERT_FALSE(rig.monitor.Check(0, rig.Inputs()));
    rig.model_output[2] = value;
    EXPECT_TRUE(rig.monitor.Check(1, rig.Inputs())) << text;
    EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kModelOutput);
    EXPECT_EQ(rig.monitor.fault().cycle, 1u);
    EXPECT_EQ(rig.monitor.fault().text(), text);
  }
  // At the bound is still in range; no model used this cycle is no fault.
  Rig rig;
  rig.model_output[2] = -5000.0;
  EXPECT_FALSE(rig.monitor.Check(0, rig.Inputs()));
  FaultMonitorInputs none = rig.Inputs();
  none.model_output = {};
  EXPECT_FALSE(rig.monitor.Check(1, none));
}

TEST(FaultMonitor, StaleVisionTripsOnlyWhileVisionMatters) {
  Rig rig;
  FaultMonitorInputs in = rig.Inputs();
  in.vision_age_s = 0.05;  // at the limit
  EXPECT_FALSE(rig.monitor.Check(0, in));
  in.vision_required = false;
  in.vision_age_s = 3.0;  // old, but not reaching
  EXPECT_FALSE(rig.monitor.Check(1, in));
  in.vision_required = true;
  EXPECT_TRUE(rig.monitor.Check(2, in));
  EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kStaleVision);
  EXPECT_EQ(rig.monitor.fault().cycle, 2u);
  EXPECT_EQ(rig.monitor.fault().text(), "vision frame 3.000 s old while reaching (limit 0.050 s)");

  // No frame yet, or an age that is not a number, is stale too.
  for (double age : {kInf, kNaN}) {
    Rig other;
    FaultMonitorInputs bad = other.Inputs();
    bad.vision_age_s = age;
    EXPECT_TRUE(other.monitor.Check(0, bad)) << age;
    EXPECT_EQ(other.monitor.fault().cause, FaultCause::kStaleVision);
  }
}

TEST(FaultMonitor, OverrunStreakOfNMinusOneDoesNotTripButNDoes) {
  Rig rig;  // overrun_streak = 4
  FaultMonitorInputs in = rig.Inputs();
  std::uint64_t c = 0;
  // Streaks of 3 separated by good cycles never trip.
  for (int round = 0; round < 5; ++round) {
    in.overrun = true;
    for (int i = 0; i < 3; ++i) EXPECT_FALSE(rig.monitor.Check(c++, in)) << round << " " << i;
    EXPECT_EQ(rig.monitor.overrun_run(), 3);
    in.overrun = false;
    EXPECT_FALSE(rig.monitor.Check(c++, in));
    EXPECT_EQ(rig.monitor.overrun_run(), 0);
  }
  in.overrun = true;
  for (int i = 0; i < 3; ++i) ASSERT_FALSE(rig.monitor.Check(c++, in));
  const std::uint64_t fourth = c;
  EXPECT_TRUE(rig.monitor.Check(c++, in));
  EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kOverrunStreak);
  EXPECT_EQ(rig.monitor.fault().cycle, fourth);
  EXPECT_EQ(rig.monitor.fault().text(), "4 consecutive loop overruns (limit 4)");

  // Reset starts a new streak.
  rig.monitor.Reset();
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(rig.monitor.Check(c++, in));
  EXPECT_TRUE(rig.monitor.Check(c++, in));
}

// A reload: the new limits apply from the next Check; the latch, the streak so far and the
// groups' names stay.
TEST(FaultMonitor, RetuneKeepsTheLatchTheStreakAndTheNames) {
  Rig rig;  // overrun_streak = 4
  FaultMonitorInputs in = rig.Inputs();
  in.overrun = true;
  for (std::uint64_t c = 0; c < 3; ++c) ASSERT_FALSE(rig.monitor.Check(c, in));
  FaultMonitorConfig longer = rig.config;
  longer.overrun_streak = 6;
  FaultMonitor::Validate(longer);
  rig.monitor.Retune(longer);
  EXPECT_EQ(rig.monitor.overrun_run(), 3) << "the streak so far is kept";
  EXPECT_FALSE(rig.monitor.Check(3, in)) << "4 no longer trips";
  EXPECT_FALSE(rig.monitor.Check(4, in));
  EXPECT_TRUE(rig.monitor.Check(5, in)) << "the 6th does";

  in.overrun = false;
  rig.monitor.Reset();
  rig.joints[1].faults[2] = hal::kFaultDevice;
  in = rig.Inputs();
  ASSERT_TRUE(rig.monitor.Check(6, in));
  rig.monitor.Retune(rig.config);
  EXPECT_TRUE(rig.monitor.faulted()) << "a reload acknowledges nothing";
  EXPECT_EQ(rig.monitor.fault().text(), "head joint 2: device fault") << "names kept";

  FaultMonitorConfig bad = rig.config;
  bad.overrun_streak = 0;
  EXPECT_THROW(FaultMonitor::Validate(bad), std::invalid_argument);
  bad = rig.config;
  bad.max_vision_age_s = kNaN;
  EXPECT_THROW(FaultMonitor::Validate(bad), std::invalid_argument);
}

TEST(FaultMonitor, SimultaneousCausesRecordTheJointFirst) {
  Rig rig;
  FaultMonitorInputs in = rig.Inputs();
  rig.joints[1].faults[0] = hal::kFaultSilent;
  rig.model_output[0] = kNaN;
  in.vision_age_s = 1.0;
  EXPECT_TRUE(rig.monitor.Check(0, in));
  EXPECT_EQ(rig.monitor.fault().cause, FaultCause::kJointFault);
}

TEST(FaultMonitor, LongGroupNameIsCutAndTheDescriptionStaysTerminated) {
  Rig rig;
  const std::vector<std::string> names{std::string(200, 'g')};
  rig.monitor.Configure(rig.config, names);
  rig.joints[0].faults[6] = 0xffffffffu;  // every flag, known and unknown
  ASSERT_TRUE(rig.monitor.Check(0, rig.Inputs()));
  const std::string text(rig.monitor.fault().text());
  EXPECT_EQ(text.substr(0, kGroupNameSize - 1), std::string(kGroupNameSize - 1, 'g'));
  EXPECT_LT(text.size(), kFaultDescriptionSize);
  EXPECT_NE(text.find("silent, device fault, bus-off"), std::string::npos) << text;
}

TEST(FaultMonitor, CheckAndResetNeverAllocate) {
  Rig rig;
  FaultMonitorInputs in = rig.Inputs();
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  std::uint64_t c = 0;
  // Every cause in turn: trip, latch, reset.
  for (int cause = 0; cause < 4; ++cause) {
    for (int i = 0; i < 10; ++i) rig.monitor.Check(c++, in);
    rig.joints[0].faults[1] = cause == 0 ? hal::kFaultSilent : hal::kNoFault;
    rig.model_output[1] = cause == 1 ? kNaN : 1.0;
    in.vision_age_s = cause == 2 ? 10.0 : 0.01;
    in.overrun = cause == 3;
    for (int i = 0; i < 10; ++i) rig.monitor.Check(c++, in);
    test_support::CountAllocations(false);
    EXPECT_TRUE(rig.monitor.faulted()) << cause;
    test_support::CountAllocations(true);
    rig.joints[0].faults[1] = hal::kNoFault;
    rig.model_output[1] = 1.0;
    in.vision_age_s = 0.01;
    in.overrun = false;
    rig.monitor.Reset();
  }
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
}

TEST(FaultMonitor, ConfigSchemaLoadsAndChecksTheKeys) {
  const auto loaded = config::LoadString<FaultMonitorConfig>(
      "{max_vision_age_s: 0.2, overrun_streak: 7, model_output_bound: 900, safe_state: idle}",
      "t.yaml");
  EXPECT_EQ(loaded.max_vision_age_s, 0.2);
  EXPECT_EQ(loaded.overrun_streak, 7);
  EXPECT_EQ(loaded.model_output_bound, 900.0);
  EXPECT_EQ(loaded.safe_state, SafeStateAction::kIdle);
  EXPECT_EQ(config::LoadString<FaultMonitorConfig>("{}", "t.yaml").safe_state,
            SafeStateAction::kHold);

  EXPECT_THROW((void)config::LoadString<FaultMonitorConfig>("{overrun_streak: 0}", "t.yaml"),
               config::ConfigError);
  EXPECT_THROW((void)config::LoadString<FaultMonitorConfig>("{safe_state: brake}", "t.yaml"),
               config::ConfigError);
  FaultMonitorConfig invalid;
  invalid.overrun_streak = 0;
  EXPECT_THROW(FaultMonitor{invalid}, std::invalid_argument);
}

}  // namespace
}  // namespace cubreach::control
