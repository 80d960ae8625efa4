#pragma once

/// @file
/// What cubreachd does every control cycle, and how the control socket talks to it.
///
/// The real-time side (Run, once per cycle): read every joint group, apply the requests that
/// arrived from the socket through the supervisor, run the fault monitor, force FAULT and
/// command the arm's safe state in the same cycle when it trips, command the posture of a
/// new state (hold, idle), and publish a status snapshot.
///
/// The socket side (one thread: Submit, TakeDecision, Handle, status): requests go to the
/// loop through an SPSC ring and decisions come back through another; the status is read
/// from a triple buffer. Nothing is shared under a lock.

#include <array>
#include <chrono>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/protocol.h"
#include "apps/cubreachd/supervisor.h"
#include "control/safety/fault_monitor.h"
#include "hal/joint_group.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/spsc_ring.h"
#include "rt/triple_buffer.h"

namespace cubreach::daemon {

/// A request on its way to the loop.
struct RequestMessage {
  std::uint64_t id{0};
  Trigger trigger{Trigger::kHold};
  /// CLOCK_MONOTONIC time after which the loop refuses it: a client that gave up waiting
  /// must not see its command obeyed later.
  std::int64_t expires_ns{std::numeric_limits<std::int64_t>::max()};
};

/// The loop's answer to one request.
struct DecisionMessage {
  std::uint64_t id{0};
  Decision decision{};
  std::uint64_t cycle{0};  ///< the cycle that decided
};

/// One joint group as the last cycle saw it.
struct GroupStatus {
  std::array<char, control::kGroupNameSize> name{};
  hal::FaultMask faults{hal::kNoFault};  ///< union over the group's joints
  hal::ControlMode mode{hal::ControlMode::kIdle};
  hal::Status last_command{hal::Status::kOk};  ///< of the last posture command (hold, idle)
};

/// What `status` shows; published by the loop every cycle. Trivially copyable.
struct DaemonStatus {
  bool running{false};  ///< false until the first cycle ran
  std::uint64_t cycle{0};
  SupervisorState state{SupervisorState::kIdle};
  control::FaultRecord fault{};       ///< the latched fault (cause kNone when there is none)
  control::FaultRecord last_fault{};  ///< the most recent fault, kept after recovery
  control::SafeStateAction safe_state{control::SafeStateAction::kHold};
  int overrun_run{0};
  std::array<Transition, kTransitionHistory> transitions{};  ///< newest first
  std::size_t num_recent_transitions{0};
  std::uint64_t num_transitions{0};
  std::array<GroupStatus, control::kMaxMonitoredGroups> groups{};
  int num_groups{0};
  std::uint64_t requests_decided{0};
};

class DaemonCycle {
 public:
  /// `groups` (at most control::kMaxMonitoredGroups) must outlive this object, as must
  /// `events` (may be null). Throws std::invalid_argument for a bad config or too many
  /// groups.
  DaemonCycle(std::vector<hal::JointGroup*> groups, const control::FaultMonitorConfig& config,
              rt::EventLog* events);
  DaemonCycle(const DaemonCycle&) = delete;
  DaemonCycle& operator=(const DaemonCycle&) = delete;

  // --- real-time side (the loop's thread) ---

  /// One cycle. Real-time safe.
  void Run(const rt::CycleInfo& cycle);

  /// Read-only views for the loop's own use (and tests running the loop inline).
  const Supervisor& supervisor() const { return supervisor_; }
  Supervisor& mutable_supervisor() { return supervisor_; }
  const control::FaultMonitor& monitor() const { return monitor_; }
  std::span<const hal::JointState> joint_states() const { return states_; }
  /// The positions the daemon commands to group `g` (the hold set-point), or empty when it
  /// commands none (idle, or no posture yet). For the recorder.
  std::span<const double> position_setpoints(std::size_t g) const {
    if (posture_ != Posture::kHold) return {};
    return hold_positions_[g];
  }

  // --- socket side (one thread) ---

  /// Queues a request for the next cycle; returns its id, or 0 when the queue is full. A
  /// cycle that starts more than `expiry` after this call refuses it.
  std::uint64_t Submit(Trigger trigger,
                       std::chrono::nanoseconds expiry = std::chrono::nanoseconds::max());
  /// The decision on request `id` if the loop made it. Answers come in the order they were
  /// decided; those popped before `id`'s are discarded (the socket waits for one at a time).
  std::optional<DecisionMessage> TakeDecision(std::uint64_t id);
  /// Submit, then wait for the decision up to `timeout`. Empty when the loop did not answer.
  std::optional<DecisionMessage> Decide(Trigger trigger, std::chrono::milliseconds timeout);
  /// The latest status the loop published.
  const DaemonStatus& status();

  /// Answers a control-socket request: `status`, and `hold` / `idle` through the supervisor.
  /// The other commands are refused until their activities are wired into the daemon.
  nlohmann::json Handle(const Request& request,
                        std::chrono::milliseconds timeout = std::chrono::milliseconds(1000));

 private:
  void Answer(const RequestMessage& request, const Decision& decision, std::uint64_t cycle);
  enum class Posture : std::uint8_t { kNone, kHold, kIdle };
  void CommandPosture(SupervisorState state, std::uint64_t cycle);
  void CommandGroup(std::size_t group);
  void RetryBusyGroups();
  void PostFault(std::uint64_t cycle);
  void Publish(std::uint64_t cycle);
  static DaemonStatus InitialStatus(const std::vector<hal::JointGroup*>& groups,
                                    const control::FaultMonitorConfig& config);

  std::vector<hal::JointGroup*> groups_;
  std::vector<hal::JointState> states_;
  std::vector<std::vector<double>> hold_positions_;  // sized once
  rt::EventLog* events_;
  control::FaultMonitor monitor_;
  Supervisor supervisor_;
  control::FaultRecord last_fault_{};
  // The state whose posture was last commanded; the initial IDLE keeps the backend's own.
  SupervisorState postured_state_{SupervisorState::kIdle};
  Posture posture_{Posture::kNone};
  std::array<hal::Status, control::kMaxMonitoredGroups> last_command_{};
  std::uint64_t requests_decided_{0};

  rt::SpscRing<RequestMessage, 16> requests_;
  rt::SpscRing<DecisionMessage, 16> decisions_;
  std::array<DecisionMessage, 16> answers_{};  // this cycle's, sent after its status
  std::size_t num_answers_{0};
  rt::TripleBuffer<DaemonStatus> status_;
  std::uint64_t next_request_id_{1};  // socket side
};

/// The status as the JSON `result` of a `status` reply.
nlohmann::json StatusToJson(const DaemonStatus& status);

}  // namespace cubreach::daemon
