// Every enumerator that a log line or `status` names has a name of its own: non-empty, not the
// "?" of an unknown value, and distinct from its siblings', so a log line never reads a number
// or confuses two states.

#include <set>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/gaze/gaze_controller.h"
#include "control/safety/fault_monitor.h"
#include "control/servo/image_servo.h"
#include "hal/types.h"

namespace cubreach::control {
namespace {

// `count` enumerators 0 … count-1; the value after them must be unknown ("?"), so that an
// enumerator added later without a name fails here.
template <typename E, typename NameOf>
void ExpectDistinctNames(int count, NameOf name_of, const char* what) {
  std::set<std::string> seen;
  for (int i = 0; i < count; ++i) {
    const std::string name(name_of(static_cast<E>(i)));
    EXPECT_FALSE(name.empty()) << what << " " << i;
    EXPECT_NE(name, "?") << what << " " << i;
    EXPECT_TRUE(seen.insert(name).second) << what << " " << i << " repeats '" << name << "'";
  }
  EXPECT_EQ(std::string(name_of(static_cast<E>(count))), "?")
      << what << ": an enumerator after the " << count << " named here";
}

TEST(EnumNames, EveryEnumeratorHasADistinctName) {
  const auto to_string = [](auto e) { return std::string_view(ToString(e)); };
  ExpectDistinctNames<Phase>(8, to_string, "Phase");
  ExpectDistinctNames<Outcome>(9, to_string, "Outcome");
  ExpectDistinctNames<Mode>(5, to_string, "Mode");
  ExpectDistinctNames<ServoStatus>(7, to_string, "ServoStatus");
  ExpectDistinctNames<GazeStatus>(4, to_string, "GazeStatus");
  ExpectDistinctNames<BabblerPhase>(5, to_string, "BabblerPhase");
  ExpectDistinctNames<FaultCause>(kNumFaultCauses, to_string, "FaultCause");
  const auto hal_to_string = [](auto e) { return std::string_view(hal::ToString(e)); };
  ExpectDistinctNames<hal::Status>(7, hal_to_string, "hal::Status");
  ExpectDistinctNames<hal::ControlMode>(4, hal_to_string, "hal::ControlMode");
}

TEST(EnumNames, EveryFaultBitHasADistinctNameAndMasksListThem) {
  std::set<std::string> seen{std::string(hal::Name(hal::kNoFault))};
  hal::FaultMask all = 0;
  for (hal::JointFault bit : hal::kJointFaults) {
    const std::string name(hal::Name(bit));
    EXPECT_FALSE(name.empty()) << bit;
    EXPECT_NE(name, "?") << bit;
    EXPECT_TRUE(seen.insert(name).second) << bit << " repeats '" << name << "'";
    all |= bit;
  }
  // The bit after the known ones is unknown, so a new bit without a name fails here.
  EXPECT_EQ(hal::Name(static_cast<hal::JointFault>((all + 1) & ~all)), "?");
  EXPECT_EQ(hal::DescribeFaults(hal::kNoFault), "none");
  EXPECT_EQ(hal::DescribeFaults(hal::kFaultSilent | hal::kFaultBusOff), "silent, bus-off");
  EXPECT_EQ(hal::DescribeFaults(hal::kFaultDevice | 0x40u), "device fault, unknown (0x40)");
  // The real-time form cuts where its buffer ends.
  std::array<char, 8> small;
  EXPECT_EQ(hal::DescribeFaults(hal::kFaultCommunication, small), "command");
}

}  // namespace
}  // namespace cubreach::control
