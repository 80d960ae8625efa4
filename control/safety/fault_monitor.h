#pragma once

/// @file
/// The daemon's fault monitor (issue 8): evaluated once per control cycle, it turns what the
/// cycle knows (the joints' fault flags, the age of the vision frame while it matters, the
/// model output used, loop overruns) into OK or a latched fault with its cause, so that the
/// arm can be put into its safe state within the same cycle. A fault stays until Reset(): a
/// fault that clears by itself (a board that speaks again) must still be acknowledged by a
/// person, because the arm stopped for a reason somebody should look at.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "core/config_schema.h"
#include "hal/joint_group.h"

namespace cubreach::control {

/// What the arm does in FAULT.
enum class SafeStateAction {
  kHold,  ///< position mode, set-points = the positions measured when the fault tripped
  kIdle,  ///< every joint to idle (no torque: the arm falls if unsupported)
};
const char* ToString(SafeStateAction action);

struct FaultMonitorConfig {
  /// While reaching, a vision frame older than this faults [s] (the servo would act on a
  /// picture of the past).
  double max_vision_age_s{0.1};
  /// This many consecutive overrunning cycles fault (one late cycle is tolerated).
  int overrun_streak{5};
  /// A model output whose magnitude exceeds this is out of range (image coordinates [px]
  /// and their derivatives: a trained model stays within a few thousand).
  double model_output_bound{1.0e4};
  SafeStateAction safe_state{SafeStateAction::kHold};
};

enum class FaultCause : std::uint8_t {
  kNone,
  kJointFault,     ///< a joint reports a fault flag (silent board, device fault, bus-off, …)
  kStaleVision,    ///< vision older than max_vision_age_s while it matters
  kModelOutput,    ///< the model output used this cycle is NaN, infinite or out of range
  kOverrunStreak,  ///< overrun_streak consecutive overrunning cycles
};
inline constexpr int kNumFaultCauses = 5;
/// "joint fault", "stale vision", …; "none" for kNone.
const char* ToString(FaultCause cause);

/// Groups and joints one monitor can name in its description.
inline constexpr int kMaxMonitoredGroups = 8;
inline constexpr std::size_t kFaultDescriptionSize = 160;
inline constexpr std::size_t kGroupNameSize = 32;

/// A latched fault: trivially copyable, so that it can cross threads through rt buffers.
struct FaultRecord {
  FaultCause cause{FaultCause::kNone};
  std::uint64_t cycle{0};  ///< the cycle at which it tripped
  std::int64_t time_ns{0};  ///< that cycle's wake-up (FaultMonitorInputs::now_ns)
  /// The wake-up of the last cycle checked without a fault before it (0: none since the
  /// monitor was configured or reset). A cause that began at T was missed by every cycle up to
  /// this one: how late the monitor was, whatever the scheduler did to the cycles after it.
  std::int64_t previous_cycle_ns{0};
  /// What tripped, e.g. "right_arm joint 3: silent, bus-off"; NUL-terminated.
  std::array<char, kFaultDescriptionSize> description{};
  // Details for a log event (numbers only): the group and joint of a joint fault and its
  // mask; the value that was out of range.
  int group{-1};
  int joint{-1};
  hal::FaultMask mask{hal::kNoFault};
  double value{0.0};

  bool faulted() const { return cause != FaultCause::kNone; }
  std::string_view text() const { return description.data(); }
};

/// What one cycle tells the monitor.
struct FaultMonitorInputs {
  std::span<const hal::JointState> joints;  ///< every joint group's state read this cycle
  bool vision_required{false};              ///< vision matters now (reaching)
  double vision_age_s{0.0};                 ///< age of the latest frame (+inf: none yet)
  std::span<const double> model_output;     ///< the model output used (empty: none this cycle)
  bool overrun{false};                      ///< the loop reported an overrun for this cycle
  std::int64_t now_ns{0};  ///< the cycle's wake-up, CLOCK_MONOTONIC (kept with a fault)
};

/// Copyable value type. Configure from a non-real-time thread before the loop uses it;
/// Check and Reset are real-time safe (no allocation, lock, exception or log formatting) and
/// are called from the loop's thread only.
class FaultMonitor {
 public:
  FaultMonitor() = default;
  /// Throws std::invalid_argument for a config the schema would refuse.
  explicit FaultMonitor(const FaultMonitorConfig& config) { Configure(config, {}); }

  /// Sets the config and the groups' names (used in descriptions, in the order of the
  /// states given to Check; longer names are cut). Clears any fault.
  void Configure(const FaultMonitorConfig& config, std::span<const std::string> group_names);

  /// Evaluates cycle `cycle`. A new fault trips in this call; once faulted, the record stays
  /// as it was (the first cause is the one shown) until Reset. Returns whether faulted.
  /// When several causes appear in the same cycle, the first of joints, model output,
  /// vision, overruns is recorded.
  bool Check(std::uint64_t cycle, const FaultMonitorInputs& inputs);

  /// Clears the latch and the overrun streak (recovery, by command only).
  void Reset();

  /// Throws std::invalid_argument for a config Configure would refuse.
  static void Validate(const FaultMonitorConfig& config);
  /// Replaces the config (a reload), keeping the groups' names, a latched fault and the
  /// overrun streak. Real-time safe; `config` must have passed Validate.
  void Retune(const FaultMonitorConfig& config) { config_ = config; }

  bool faulted() const { return fault_.faulted(); }
  const FaultRecord& fault() const { return fault_; }
  const FaultMonitorConfig& config() const { return config_; }
  /// Consecutive overrunning cycles up to the last Check.
  int overrun_run() const { return overrun_run_; }

 private:
  void Trip(std::uint64_t cycle, std::int64_t now_ns, FaultCause cause);

  FaultMonitorConfig config_{};
  std::array<std::array<char, kGroupNameSize>, kMaxMonitoredGroups> group_names_{};
  int num_named_groups_{0};
  int overrun_run_{0};
  std::int64_t last_clear_ns_{0};  ///< the wake-up of the last Check that found no fault
  FaultRecord fault_{};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct EnumNames<control::SafeStateAction> {
  static constexpr std::array<std::pair<control::SafeStateAction, std::string_view>, 2> kNames{{
      {control::SafeStateAction::kHold, "hold"},
      {control::SafeStateAction::kIdle, "idle"},
  }};
};
template <>
struct Schema<control::FaultMonitorConfig> {
  static void Describe(Fields<control::FaultMonitorConfig>* f);
};
}  // namespace cubreach::config
