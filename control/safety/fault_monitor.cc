#include "control/safety/fault_monitor.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::control {

namespace {

// Writes text into a fixed char array, always NUL-terminated, cutting what does not fit:
// a fault's description is composed inside the cycle, where snprintf's locale machinery and
// fmt's buffers have no place.
class FixedText {
 public:
  explicit FixedText(std::span<char> out) : out_(out) { out_[0] = '\0'; }

  FixedText& operator<<(std::string_view text) {
    for (char c : text) {
      if (length_ + 1 >= out_.size()) break;
      out_[length_++] = c;
    }
    out_[length_] = '\0';
    return *this;
  }

  FixedText& operator<<(long long value) {
    char digits[24];
    int n = 0;
    const bool negative = value < 0;
    // Through unsigned so that the most negative value does not overflow.
    unsigned long long magnitude = negative ? 0ull - static_cast<unsigned long long>(value)
                                            : static_cast<unsigned long long>(value);
    do {
      digits[n++] = static_cast<char>('0' + magnitude % 10);
      magnitude /= 10;
    } while (magnitude != 0);
    if (negative) *this << "-";
    while (n > 0) *this << std::string_view(&digits[--n], 1);
    return *this;
  }

  /// Three decimals; nan and inf spelt out.
  FixedText& Number(double value) {
    if (std::isnan(value)) return *this << "nan";
    if (std::isinf(value)) return *this << (value > 0 ? "inf" : "-inf");
    if (std::abs(value) >= 1e15) return *this << (value > 0 ? ">1e15" : "<-1e15");
    const long long milli = std::llround(std::abs(value) * 1000.0);
    if (value < 0 && milli != 0) *this << "-";
    *this << milli / 1000 << ".";
    const long long fraction = milli % 1000;
    if (fraction < 100) *this << "0";
    if (fraction < 10) *this << "0";
    return *this << fraction;
  }

 private:
  std::span<char> out_;
  std::size_t length_{0};
};

}  // namespace

const char* ToString(SafeStateAction action) {
  return action == SafeStateAction::kHold ? "hold" : "idle";
}

const char* ToString(FaultCause cause) {
  switch (cause) {
    case FaultCause::kNone:
      return "none";
    case FaultCause::kJointFault:
      return "joint fault";
    case FaultCause::kStaleVision:
      return "stale vision";
    case FaultCause::kModelOutput:
      return "bad model output";
    case FaultCause::kOverrunStreak:
      return "overrun streak";
  }
  return "?";
}

void FaultMonitor::Configure(const FaultMonitorConfig& config,
                             std::span<const std::string> group_names) {
  Validate(config);
  config_ = config;
  group_names_ = {};
  num_named_groups_ =
      static_cast<int>(std::min<std::size_t>(group_names.size(), kMaxMonitoredGroups));
  for (int g = 0; g < num_named_groups_; ++g) {
    const std::string& name = group_names[static_cast<std::size_t>(g)];
    const std::size_t n = std::min(name.size(), kGroupNameSize - 1);
    std::copy_n(name.begin(), n, group_names_[static_cast<std::size_t>(g)].begin());
  }
  Reset();
}

void FaultMonitor::Validate(const FaultMonitorConfig& config) {
  if (!(config.max_vision_age_s > 0.0) || config.overrun_streak < 1 ||
      !(config.model_output_bound > 0.0)) {
    throw std::invalid_argument(fmt::format(
        "fault monitor: max_vision_age_s ({}) and model_output_bound ({}) must be > 0 and "
        "overrun_streak ({}) >= 1",
        config.max_vision_age_s, config.model_output_bound, config.overrun_streak));
  }
}

void FaultMonitor::Reset() {
  fault_ = FaultRecord{};
  overrun_run_ = 0;
  last_clear_ns_ = 0;
}

void FaultMonitor::Trip(std::uint64_t cycle, std::int64_t now_ns, FaultCause cause) {
  fault_.cause = cause;
  fault_.cycle = cycle;
  fault_.time_ns = now_ns;
  fault_.previous_cycle_ns = last_clear_ns_;
}

bool FaultMonitor::Check(std::uint64_t cycle, const FaultMonitorInputs& inputs) {
  // The streak is counted even while faulted, so that overrun_run() stays truthful.
  overrun_run_ = inputs.overrun ? overrun_run_ + 1 : 0;
  if (faulted()) return true;

  FixedText text(fault_.description);
  for (std::size_t g = 0; g < inputs.joints.size(); ++g) {
    const hal::JointState& state = inputs.joints[g];
    for (std::size_t j = 0; j < state.faults.size(); ++j) {
      const hal::FaultMask mask = state.faults[j];
      if (mask == hal::kNoFault) continue;
      Trip(cycle, inputs.now_ns, FaultCause::kJointFault);
      fault_.group = static_cast<int>(g);
      fault_.joint = static_cast<int>(j);
      fault_.mask = mask;
      if (static_cast<int>(g) < num_named_groups_) {
        text << std::string_view(group_names_[g].data());
      } else {
        text << "group " << static_cast<long long>(g);
      }
      text << " joint " << static_cast<long long>(j) << ": ";
      std::array<char, kFaultDescriptionSize> flags;
      text << hal::DescribeFaults(mask, flags);
      return true;
    }
  }

  for (std::size_t i = 0; i < inputs.model_output.size(); ++i) {
    const double v = inputs.model_output[i];
    if (std::isfinite(v) && std::abs(v) <= config_.model_output_bound) continue;
    Trip(cycle, inputs.now_ns, FaultCause::kModelOutput);
    fault_.value = v;
    text << "model output " << static_cast<long long>(i) << " is ";
    if (std::isfinite(v)) {
      text.Number(v) << ", beyond +/-";
      text.Number(config_.model_output_bound);
    } else {
      text.Number(v);
    }
    return true;
  }

  // A NaN age (a broken clock) is as untrustworthy as an old frame.
  if (inputs.vision_required && !(inputs.vision_age_s <= config_.max_vision_age_s)) {
    Trip(cycle, inputs.now_ns, FaultCause::kStaleVision);
    fault_.value = inputs.vision_age_s;
    text << "vision frame ";
    text.Number(inputs.vision_age_s) << " s old while reaching (limit ";
    text.Number(config_.max_vision_age_s) << " s)";
    return true;
  }

  if (overrun_run_ >= config_.overrun_streak) {
    Trip(cycle, inputs.now_ns, FaultCause::kOverrunStreak);
    fault_.value = overrun_run_;
    text << static_cast<long long>(overrun_run_) << " consecutive loop overruns (limit "
         << static_cast<long long>(config_.overrun_streak) << ")";
    return true;
  }
  last_clear_ns_ = inputs.now_ns;
  return false;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::FaultMonitorConfig>::Describe(Fields<control::FaultMonitorConfig>* f) {
  using C = control::FaultMonitorConfig;
  f->Add("max_vision_age_s", &C::max_vision_age_s,
         "While reaching, a vision frame older than this faults [s]", Range{0.001, 10.0});
  f->Add("overrun_streak", &C::overrun_streak,
         "This many consecutive overrunning loop cycles fault", Range{1, 100000});
  f->Add("model_output_bound", &C::model_output_bound,
         "A model output (image px and derivatives) beyond +/- this faults", Range{1.0, 1.0e9});
  f->Add("safe_state", &C::safe_state,
         "What the arm does in FAULT: hold (position mode at the measured positions) or idle");
}
}  // namespace cubreach::config
