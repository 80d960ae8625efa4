#include <array>

#include <fmt/format.h>

#include "hal/backend_registry.h"
#include "hal/lifecycle.h"
#include "hal/robot.h"
#include "hal/types.h"
#include "rt/clock.h"

namespace cubreach::hal {

const char* ToString(Status status) {
  switch (status) {
    case Status::kOk: return "ok";
    case Status::kUnsupported: return "unsupported";
    case Status::kInvalidArgument: return "invalid argument";
    case Status::kNotEnabled: return "not enabled";
    case Status::kFault: return "fault";
    case Status::kBusy: return "busy";
    case Status::kTimeout: return "timeout";
  }
  return "?";
}

const char* ToString(ControlMode mode) {
  switch (mode) {
    case ControlMode::kIdle: return "idle";
    case ControlMode::kPosition: return "position";
    case ControlMode::kDirect: return "direct";
    case ControlMode::kVelocity: return "velocity";
  }
  return "?";
}

const char* ToString(Lifecycle lifecycle) {
  static constexpr std::array<const char*, 3> kNames{"inactive", "active", "error"};  // in order
  const auto l = static_cast<std::size_t>(lifecycle);
  return l < kNames.size() ? kNames[l] : "?";
}

std::optional<Status> ActivateAnswerOutsideInactive(Lifecycle lifecycle) {
  switch (lifecycle) {
    case Lifecycle::kActive:
      return Status::kOk;
    case Lifecycle::kError:  // left only to inactive, by the backend
      return Status::kFault;
    case Lifecycle::kInactive:
      break;
  }
  return std::nullopt;
}

std::string_view Name(JointFault fault) {
  switch (fault) {
    case kNoFault: return "none";
    case kFaultSilent: return "silent";
    case kFaultDevice: return "device fault";
    case kFaultBusOff: return "bus-off";
    case kFaultLimit: return "beyond limits";
    case kFaultCommunication: return "commands not delivered";
  }
  return "?";
}

std::string_view DescribeFaults(FaultMask faults, std::span<char> out) noexcept {
  std::size_t n = 0;
  const auto put = [&](std::string_view text) {
    for (char c : text) {
      if (n + 1 >= out.size()) break;
      out[n++] = c;
    }
  };
  if (faults == kNoFault) put(Name(kNoFault));
  FaultMask known = 0;
  for (JointFault bit : kJointFaults) {
    known |= bit;
    if ((faults & bit) == 0) continue;
    if (n > 0) put(", ");
    put(Name(bit));
  }
  if ((faults & ~known) != 0) {
    if (n > 0) put(", ");
    put("unknown (0x");
    char digits[8];
    int k = 0;
    for (FaultMask rest = faults & ~known; rest != 0; rest >>= 4) {
      digits[k++] = "0123456789abcdef"[rest & 0xf];
    }
    while (k > 0) put(std::string_view(&digits[--k], 1));
    put(")");
  }
  out[n] = '\0';
  return {out.data(), n};
}

std::string DescribeFaults(FaultMask faults) {
  std::array<char, 128> text;
  return std::string(DescribeFaults(faults, text));
}

JointGroup* Robot::joint_group(std::string_view name) const {
  for (const auto& group : groups_) {
    if (group->name() == name) return group.get();
  }
  return nullptr;
}

std::vector<std::string> Robot::joint_group_names() const {
  std::vector<std::string> names;
  for (const auto& group : groups_) names.push_back(group->name());
  return names;
}

void Robot::AddJointGroup(std::unique_ptr<JointGroup> group) { groups_.push_back(std::move(group)); }

std::int64_t Robot::now_ns() const { return rt::MonotonicNanos(); }

template <typename Product>
const typename Registry<Product>::Entry& Registry<Product>::Get(
    std::string_view name, const config::Section* where) const {
  const auto it = entries_.find(name);
  if (it == entries_.end()) {
    std::string known;
    for (const auto& [n, e] : entries_) known += (known.empty() ? "" : ", ") + n;
    const std::string message = fmt::format("unknown backend '{}'; known: {}", name,
                                            known.empty() ? "none registered" : known);
    if (where == nullptr || !where->node.IsDefined()) {
      throw config::ConfigError("", 0, 0, "backend", message);
    }
    config::Context ctx(where->file, where->key);
    ctx.Push("backend");
    const YAML::Node at = where->node["backend"];
    ctx.Fail(at.IsDefined() ? at : where->node, message);
  }
  return it->second;
}
template class Registry<Robot>;
template class Registry<StereoCamera>;

RobotRegistry& Robots() {
  static RobotRegistry registry;
  return registry;
}

CameraRegistry& Cameras() {
  static CameraRegistry registry;
  return registry;
}

}  // namespace cubreach::hal

namespace cubreach::config {
void Schema<hal::BackendSelection>::Describe(Fields<hal::BackendSelection>* f) {
  f->Add("backend", &hal::BackendSelection::backend, "Name of the backend", NonEmpty{});
  f->Add("options", &hal::BackendSelection::options,
         "The backend's own options (see `cubreach config defaults --backend NAME`)");
}
}  // namespace cubreach::config
