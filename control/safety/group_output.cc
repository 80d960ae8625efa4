#include "control/safety/group_output.h"

#include <algorithm>

namespace cubreach::control {

void GroupOutput::Configure(std::span<const hal::JointLimits> limits,
                            const SetpointLimiterConfig& config) {
  limiter_.Configure(limits, config);
  before_ = limiter_;
  setpoints_.assign(limits.size(), 0.0);
}

const LimitReport& GroupOutput::Limit(const GroupCommand& command, const hal::JointState& measured,
                                      double dt_s) {
  report_ = {};
  guarded_ = false;
  if (command.kind != GroupCommand::Kind::kPositions) return report_;
  if (command.restart) (void)limiter_.Reset(measured.position);
  before_ = limiter_;
  report_ = limiter_.Limit(command.target, dt_s, setpoints_);
  if (guard_ != nullptr && guard_->enabled() && before_.has_last()) {
    const Clearance next = guard_->Check(setpoints_);
    if (!next.safe) {
      for (std::size_t j = 0; j < setpoints_.size(); ++j) {
        last_setpoints_[j] = before_.last(static_cast<int>(j));
      }
      const Clearance last =
          guard_->Check(std::span<const double>(last_setpoints_.data(), setpoints_.size()));
      if (next.margin_m < last.margin_m) {
        limiter_ = before_;
        std::copy_n(last_setpoints_.begin(), setpoints_.size(), setpoints_.begin());
        guarded_ = true;
        guard_clearance_ = next;
      }
    }
  }
  return report_;
}

hal::Status GroupOutput::Write(const GroupCommand& command, hal::JointGroup* group) {
  if (command.kind == GroupCommand::Kind::kNone) return hal::Status::kOk;
  const hal::ControlMode mode =
      command.kind == GroupCommand::Kind::kIdle ? hal::ControlMode::kIdle : command.mode;
  if (!group->SupportsMode(mode)) {
    limiter_ = before_;
    return hal::Status::kUnsupported;
  }
  if (command.kind == GroupCommand::Kind::kIdle) return group->SetControlMode(mode);
  hal::Status status = hal::Status::kOk;
  if (group->control_mode() != mode) status = group->SetControlMode(mode);
  if (status == hal::Status::kOk) {
    // Not a single finite measurement or request to start from: nothing safe to write.
    status = report_.rejected && !limiter_.has_last() ? hal::Status::kInvalidArgument
                                                      : group->WritePositions(setpoints_);
  }
  if (status != hal::Status::kOk) limiter_ = before_;
  return status;
}

}  // namespace cubreach::control
