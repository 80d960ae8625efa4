#pragma once

/// @file
/// What cubreachd does every control cycle, and how the control socket talks to it.
///
/// The real-time side (Run, once per cycle) is the whole cycle, its phases in order and once
/// each: a reload's tunables → read every joint group → the supervisor's requests and the
/// fault monitor (FAULT forced in the cycle it trips) → the behaviour (the safe state at a
/// shutdown, a new state's posture, the activity's controller, or the posture going on),
/// which fills one command per group → one limiter per group (control::GroupOutput) → write
/// every group → the robot's Step (lock-step simulator) → telemetry (the joint-fault log, the
/// status, the answers, the recorder). Nothing else reads or writes a joint group in the
/// cycle: the activities' controller is a function of the cycle's joint states
/// (control/controller.h).
///
/// The socket side (one thread: Submit, TakeDecision, Handle): requests go to the loop
/// through an SPSC ring and decisions come back through another. The status is read from a
/// triple buffer and new tunables are handed over through another; the few locks on their
/// non-real-time ends (several threads read the status, reload from the socket and SIGHUP)
/// are never taken by the loop.

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "apps/cubreachd/activities.h"
#include "apps/cubreachd/joint_trajectory.h"
#include "apps/cubreachd/protocol.h"
#include "apps/cubreachd/supervisor.h"
#include "control/controller_cycle.h"
#include "control/safety/fault_monitor.h"
#include "control/safety/group_output.h"
#include "control/safety/setpoint_limiter.h"
#include "hal/joint_group.h"
#include "hal/robot.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/spsc_ring.h"
#include "rt/triple_buffer.h"

namespace cubreach::daemon {

/// What a reload may change while the loop runs (docs/daemon.md: the tunables). Trivially
/// copyable.
struct DaemonTunables {
  control::FaultMonitorConfig safety{};
  control::SetpointLimiterConfig limits{};  ///< for every joint group
  /// The controller's gains, α schedule and detection gates (for the activities, if any).
  control::ControllerTunables controller{};
};

/// Cycles a shutdown waits for groups that answered kBusy before it stops anyway.
inline constexpr int kShutdownRetryCycles = 50;

/// A request on its way to the loop.
struct RequestMessage {
  std::uint64_t id{0};
  Trigger trigger{Trigger::kHold};
  /// CLOCK_MONOTONIC time after which the loop refuses it: a client that gave up waiting
  /// must not see its command obeyed later.
  std::int64_t expires_ns{std::numeric_limits<std::int64_t>::max()};
  std::int64_t count{0};  ///< babble: the poses asked for (0: the config's)
  /// hold along the trajectory the socket handed over (DaemonCycle::Handle, `trajectory`)
  bool trajectory{false};
};

/// The loop's answer to one request.
struct DecisionMessage {
  std::uint64_t id{0};
  Decision decision{};
  std::uint64_t cycle{0};  ///< the cycle that decided
};

/// The phases of one cycle (DaemonCycle::Run), in order.
enum class CyclePhase : std::uint8_t {
  kRead,       ///< every joint group read
  kMonitor,    ///< the socket's requests, the fault monitor, the supervisor
  kBehaviour,  ///< the safe state, a posture or the activity's controller: the commands
  kLimit,      ///< one limiter per group
  kWrite,      ///< every commanded group written, and what its answer means
  kStep,       ///< the robot's Step
  kTelemetry,  ///< the joint-fault log, the status, the answers, the recorder
};
inline constexpr std::size_t kNumCyclePhases = 7;
const char* ToString(CyclePhase phase);

/// How long each phase of a cycle took, measured with rt::MonotonicNanos at the phase
/// boundaries (no allocation), so that an overrun says which phase took the time. Plain.
struct PhaseTimes {
  bool valid{false};       ///< false until a cycle completed
  std::uint64_t cycle{0};  ///< the last complete cycle (the one before the status's own)
  std::array<std::int64_t, kNumCyclePhases> last_ns{};  ///< that cycle's, by CyclePhase
  std::array<std::int64_t, kNumCyclePhases> max_ns{};   ///< the longest of every cycle's
  std::int64_t work_ns{0};      ///< that cycle's Run, start to end (the phases and a reload)
  std::int64_t work_max_ns{0};  ///< the longest
};

/// One joint group as the last cycle saw it.
struct GroupStatus {
  std::array<char, control::kGroupNameSize> name{};
  hal::FaultMask faults{hal::kNoFault};  ///< union over the group's joints
  hal::ControlMode mode{hal::ControlMode::kIdle};
  hal::Status last_command{hal::Status::kOk};  ///< of the last posture command (hold, idle)
  bool enabled{false};
  hal::Lifecycle lifecycle{hal::Lifecycle::kInactive};  ///< hal/lifecycle.h
};

/// What `status` shows; published by the loop every cycle. Trivially copyable.
struct DaemonStatus {
  bool running{false};  ///< false until the first cycle ran
  std::uint64_t cycle{0};
  SupervisorState state{SupervisorState::kIdle};
  control::FaultRecord fault{};       ///< the latched fault (cause kNone when there is none)
  control::FaultRecord last_fault{};  ///< the most recent fault, kept after recovery
  control::SafeStateAction safe_state{control::SafeStateAction::kHold};
  DaemonTunables tunables{};             ///< the ones in use
  std::uint64_t tunables_generation{0};  ///< 0 at start, +1 per reload the loop applied
  std::uint64_t tunables_cycle{0};       ///< the cycle that applied the last reload
  bool stopping{false};                  ///< a shutdown was requested and the loop saw it
  int overrun_run{0};
  std::array<Transition, kTransitionHistory> transitions{};  ///< newest first
  std::size_t num_recent_transitions{0};
  std::uint64_t num_transitions{0};
  std::array<GroupStatus, control::kMaxMonitoredGroups> groups{};
  int num_groups{0};
  std::uint64_t requests_decided{0};
  PhaseTimes phases{};
  /// `trajectory`: one is being followed, and how many the loop started.
  bool trajectory_active{false};
  std::uint64_t trajectories_started{0};
  /// Tracking and reaching (when an ActivityRunner is attached).
  bool has_activities{false};
  control::ControllerStatus controller{};
  double vision_age_s{0.0};
  /// How the last reach ended (kNone before the first).
  ActivityEnd last_reach{ActivityEnd::kNone};
  std::uint64_t last_reach_cycle{0};
};

/// A posture command a group refused (not powered, faulted); kUnsupported is a locked group
/// (the simulator's torso), which takes no posture and refuses none.
bool RefusedPosture(hal::Status status);

/// DaemonCycle::Handle's answer to a request, as plain values: the control socket encodes it
/// (apps/cubreachd/status_json.h, ReplyToJson).
struct HandleResult {
  enum class Kind : std::uint8_t {
    kError,     ///< refused or not answered: `error` says why
    kStatus,    ///< `status`
    kDecision,  ///< accepted: `decision`, and `status` as published after it
    kShutdown,  ///< requested: `status` (its safe state)
  };
  std::int64_t id{0};  ///< the request's
  Kind kind{Kind::kError};
  std::string error{};
  DaemonStatus status{};
  DecisionMessage decision{};
};

class DaemonCycle;

/// Who takes each cycle after its work, in its telemetry phase (the recording). Called on the
/// loop's thread; real-time safe.
class CycleObserver {
 public:
  virtual ~CycleObserver() = default;
  /// `cycle` as cycle `info` left it, `work_end_ns` the time its work (up to the robot's
  /// Step) ended, CLOCK_MONOTONIC; `record` the activities' controller's telemetry of the
  /// last cycle it ran (null: none).
  virtual void Observe(const rt::CycleInfo& info, const DaemonCycle& cycle,
                       std::int64_t work_end_ns, const control::TelemetryRecord* record) = 0;
};

/// Observers a cycle can have (DaemonCycle::AttachObserver).
inline constexpr std::size_t kMaxCycleObservers = 4;

class DaemonCycle {
 public:
  /// `groups` (at most control::kMaxMonitoredGroups) must outlive this object, as must
  /// `events` (may be null). Throws std::invalid_argument for a bad config (also limits a
  /// group's joints cannot take) or too many groups.
  DaemonCycle(std::vector<hal::JointGroup*> groups, const DaemonTunables& tunables,
              rt::EventLog* events);
  /// With the default limiter config.
  DaemonCycle(std::vector<hal::JointGroup*> groups, const control::FaultMonitorConfig& config,
              rt::EventLog* events)
      : DaemonCycle(std::move(groups), DaemonTunables{config, {}}, events) {}
  DaemonCycle(const DaemonCycle&) = delete;
  DaemonCycle& operator=(const DaemonCycle&) = delete;

  /// The activities: BABBLING, TRAINING, TRACKING and REACHING run `runner` (not owned; it
  /// must outlive this object). Call before the loop starts. Without one, `babble`, `train`,
  /// `track` and `reach` are refused.
  void AttachActivities(ActivityRunner* runner);
  /// The robot whose Step ends the cycle's work (a lock-step simulator advances one period;
  /// hardware returns at once). Without one, whoever runs the cycle steps the robot. Not
  /// owned. Call before the loop starts.
  void AttachRobot(hal::Robot* robot) { robot_ = robot; }
  /// An observer (the recorder, the DDS publisher), called in every cycle's telemetry phase,
  /// in the order attached. Not owned. Call before the loop starts; at most
  /// kMaxCycleObservers (std::length_error beyond).
  void AttachObserver(CycleObserver* observer);

  // --- real-time side (the loop's thread) ---

  /// One cycle. Real-time safe.
  void Run(const rt::CycleInfo& cycle);

  /// Read-only views for the loop's own use (and tests running the loop inline).
  const Supervisor& supervisor() const { return supervisor_; }
  Supervisor& mutable_supervisor() { return supervisor_; }
  const control::FaultMonitor& monitor() const { return monitor_; }
  std::span<const hal::JointState> joint_states() const { return states_; }
  /// This cycle's phase times so far [ns], by CyclePhase (during the telemetry phase: its
  /// time up to the recorder's call); the last cycle's after Run.
  std::span<const std::int64_t> phase_ns() const { return phase_ns_; }
  const control::SetpointLimiter& limiter(std::size_t group) const {
    return outputs_[group].limiter();
  }

  // --- any thread ---

  /// Asks the loop to put the arm in its safe state (safety.safe_state) at its next cycle
  /// and then to finish: shutdown_done() turns true once the command was taken by every
  /// group (or refused other than kBusy, or after kShutdownRetryCycles). Requests arriving
  /// after it are refused.
  void RequestShutdown() { shutdown_requested_.store(true, std::memory_order_release); }
  bool shutdown_requested() const { return shutdown_requested_.load(std::memory_order_acquire); }
  bool shutdown_done() const { return shutdown_done_.load(std::memory_order_acquire); }

  /// Hands new tunables to the loop, which takes them at the start of its next cycle (all
  /// at once; a latched fault, the overrun streak, the last set-points and a running track
  /// or reach are kept). Built here, off the loop: throws std::invalid_argument (nothing
  /// handed over) when the limits leave a group's joints no room or the controller's
  /// tunables are invalid. Returns the generation the status will show once the
  /// loop applied it.
  std::uint64_t Retune(const DaemonTunables& tunables);
  /// Throws as Retune would, handing nothing over.
  void Validate(const DaemonTunables& tunables) const { (void)Prepare(tunables); }
  /// The latest status the loop published (a copy).
  DaemonStatus status();
  /// The positions the daemon last wrote to group `g` (the hold's set-points, as the limiter
  /// let them out), or empty when it commands none (idle, or no posture yet). For the recorder.
  std::span<const double> position_setpoints(std::size_t g) const {
    if (posture_ != Posture::kHold) return {};
    return outputs_[g].setpoints();
  }

  // --- socket side (one thread) ---

  /// Queues a request for the next cycle; returns its id, or 0 when the queue is full. A
  /// cycle that starts more than `expiry` after this call refuses it.
  std::uint64_t Submit(Trigger trigger,
                       std::chrono::nanoseconds expiry = std::chrono::nanoseconds::max(),
                       std::int64_t count = 0, bool trajectory = false);
  /// The decision on request `id` if the loop made it. Answers come in the order they were
  /// decided; those popped before `id`'s are discarded (the socket waits for one at a time).
  std::optional<DecisionMessage> TakeDecision(std::uint64_t id);
  /// Submit, then wait for the decision up to `timeout`. Empty when the loop did not answer.
  std::optional<DecisionMessage> Decide(Trigger trigger, std::chrono::milliseconds timeout,
                                        std::int64_t count = 0, bool trajectory = false);

  /// Answers a control-socket request: `status`, `hold` / `idle` and, with activities,
  /// `babble [N]`, `train`, `track` and `reach` (the ball) through the supervisor, and
  /// `shutdown` (RequestShutdown, replied to at once). `reload` and `record` are the daemon's.
  HandleResult Handle(const Request& request,
                      std::chrono::milliseconds timeout = std::chrono::milliseconds(1000));

 private:
  // Limiters for `tunables.limits`, built off the loop.
  struct PreparedTunables {
    DaemonTunables tunables{};
    std::array<control::SetpointLimiter, control::kMaxMonitoredGroups> limiters{};
    std::uint64_t generation{0};
  };
  PreparedTunables Prepare(const DaemonTunables& tunables) const;
  void ApplyTunables(const PreparedTunables& prepared, std::uint64_t cycle);

  void Answer(const RequestMessage& request, const Decision& decision, std::uint64_t cycle);
  enum class Posture : std::uint8_t { kNone, kHold, kIdle };
  // The phases of Run.
  void ReadGroups();
  std::optional<RequestMessage> TakeRequests(const rt::CycleInfo& cycle, bool stopping);
  void MonitorFaults(const rt::CycleInfo& cycle, const std::optional<RequestMessage>& recovery);
  void RunBehaviour(const rt::CycleInfo& cycle, bool stopping);
  void LimitGroups();
  void WriteGroups();
  void AfterWrite(std::uint64_t cycle);
  void LogJointFaults(std::uint64_t cycle);
  void KeepPhaseTimes(std::uint64_t cycle, std::int64_t start_ns, std::int64_t work_end_ns);

  // The behaviour: postures fill commands_, carried out by the limit and write phases.
  void CommandPosture(SupervisorState state, std::uint64_t cycle);
  void StartPosture(Posture posture);
  void RunShutdown();
  void FinishShutdown(std::uint64_t cycle);  // after the write: was the safe state taken?
  void CommandGroup(std::size_t group, bool restart);
  // The trajectory accepted (trajectory_pending_) started, or the one running followed: its
  // group's hold target moves along it. Any other posture ends it.
  void FollowTrajectory(const rt::CycleInfo& cycle);
  void ContinuePosture();
  void PostFault(std::uint64_t cycle);
  void DriveLifecycle(std::uint64_t cycle);
  void RunActivity(const rt::CycleInfo& cycle);
  bool InActivity() const {
    const SupervisorState s = supervisor_.state();
    return s == SupervisorState::kBabbling || s == SupervisorState::kTraining ||
           s == SupervisorState::kTracking || s == SupervisorState::kReaching;
  }
  void Publish(std::uint64_t cycle);
  static DaemonStatus InitialStatus(const std::vector<hal::JointGroup*>& groups,
                                    const DaemonTunables& tunables);

  std::vector<hal::JointGroup*> groups_;
  std::vector<hal::JointState> states_;
  std::array<hal::Status, control::kMaxMonitoredGroups> read_status_{};
  std::vector<std::vector<double>> hold_positions_;  // sized once: the hold's target
  // `trajectory`: the socket's validated goal (written before its request is submitted),
  // and the loop's copy it follows as the hold's moving target (FollowTrajectory).
  rt::TripleBuffer<TrajectoryGoal> trajectory_handoff_{TrajectoryGoal{}};
  TrajectoryGoal trajectory_{};
  std::array<double, kMaxTrajectoryJoints> trajectory_from_{};  // the joints when it started
  std::int64_t trajectory_start_ns_{0};
  bool trajectory_pending_{false};  // accepted this cycle: starts in the behaviour
  bool trajectory_active_{false};
  std::uint64_t trajectories_started_{0};
  // Per group, this cycle: the behaviour's command (and whether a posture made it), the one
  // limiter and its set-points, the group's answer to the write.
  std::array<control::GroupCommand, control::kMaxMonitoredGroups> commands_{};
  std::array<bool, control::kMaxMonitoredGroups> by_posture_{};
  std::array<control::GroupOutput, control::kMaxMonitoredGroups> outputs_{};
  std::array<hal::Status, control::kMaxMonitoredGroups> written_{};
  bool posture_started_{false};  // CommandPosture this cycle: refusals logged after the write
  // The hold's set-point still on its way (cut by the speed limit) into the allowed box.
  std::array<bool, control::kMaxMonitoredGroups> converging_{};
  double dt_s_{0.0};  // this cycle's period
  rt::EventLog* events_;
  ActivityRunner* activities_{nullptr};
  // The groups the activities' controller commands (groups_.size(): none such).
  std::size_t arm_group_{0}, head_group_{0};
  control::ControllerCommands activity_commands_{};
  bool activity_cycled_{false};  // this cycle: the controller's write is published back
  hal::Robot* robot_{nullptr};
  std::array<CycleObserver*, kMaxCycleObservers> observers_{};
  std::size_t num_observers_{0};
  hal::FaultMask reported_faults_{hal::kNoFault};  // the joint-fault flags last logged
  std::array<std::int64_t, kNumCyclePhases> phase_ns_{};  // this cycle's, as measured so far
  PhaseTimes phase_times_{};                              // of the last complete cycle
  std::int64_t babble_poses_{0};  // of the babble request accepted last
  ActivityEnd last_reach_{ActivityEnd::kNone};
  std::uint64_t last_reach_cycle_{0};
  control::FaultMonitor monitor_;
  Supervisor supervisor_;
  control::FaultRecord last_fault_{};
  // The state whose posture was last commanded; the initial IDLE keeps the backend's own.
  SupervisorState postured_state_{SupervisorState::kIdle};
  // The state DriveLifecycle saw last: leaving FAULT is what activates restored groups.
  SupervisorState lifecycle_state_{SupervisorState::kIdle};
  Posture posture_{Posture::kNone};
  std::array<hal::Status, control::kMaxMonitoredGroups> last_command_{};
  std::uint64_t requests_decided_{0};
  DaemonTunables tunables_{};
  std::uint64_t tunables_generation_{0};
  std::uint64_t tunables_cycle_{0};

  // Shutdown: requested from any thread, run by the loop.
  std::atomic<bool> shutdown_requested_{false};
  std::atomic<bool> shutdown_done_{false};
  bool shutdown_started_{false};
  int shutdown_cycles_{0};

  rt::SpscRing<RequestMessage, 16> requests_;
  rt::SpscRing<DecisionMessage, 16> decisions_;
  std::array<DecisionMessage, 16> answers_{};  // this cycle's, sent after its status
  std::size_t num_answers_{0};
  rt::TripleBuffer<DaemonStatus> status_;
  std::mutex status_reader_mutex_;  // the triple buffer has one reader: the readers take turns
  rt::TripleBuffer<PreparedTunables> tunables_in_;
  std::mutex tunables_writer_mutex_;  // and one writer
  std::uint64_t next_generation_{1};  // under tunables_writer_mutex_
  std::uint64_t next_request_id_{1};  // socket side
};

}  // namespace cubreach::daemon
