#include "apps/cubreachd/daemon_cycle.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include <fmt/format.h>

#include "rt/clock.h"

namespace cubreach::daemon {

namespace {

std::vector<std::string> GroupNames(const std::vector<hal::JointGroup*>& groups) {
  std::vector<std::string> names;
  for (const hal::JointGroup* g : groups) names.push_back(g->name());
  return names;
}

// The fault events name the group, the joint and the flags; `status` has the same description.
const char* FaultEventFormat(control::FaultCause cause) {
  switch (cause) {
    case control::FaultCause::kJointFault:
      return "fault at cycle {}: joint fault in {} joint {} ({}): {}";
    case control::FaultCause::kStaleVision:
      return "fault at cycle {}: vision frame {} s old while reaching";
    case control::FaultCause::kModelOutput:
      return "fault at cycle {}: model output {} is NaN or out of range";
    case control::FaultCause::kOverrunStreak:
      return "fault at cycle {}: {} consecutive loop overruns";
    case control::FaultCause::kNone:
      break;
  }
  return "fault at cycle {}";
}

Trigger TriggerOf(Command command) {
  switch (command) {
    case Command::kBabble:
      return Trigger::kBabble;
    case Command::kTrain:
      return Trigger::kTrain;
    case Command::kTrack:
      return Trigger::kTrack;
    case Command::kReach:
      return Trigger::kReach;
    case Command::kIdle:
      return Trigger::kIdle;
    default:
      return Trigger::kHold;
  }
}

}  // namespace

const char* ToString(CyclePhase phase) {
  // In the order of CyclePhase, which is the cycle's.
  static constexpr std::array<const char*, kNumCyclePhases> kNames{
      "read", "monitor", "behaviour", "limit", "write", "step", "telemetry"};
  const auto p = static_cast<std::size_t>(phase);
  return p < kNames.size() ? kNames[p] : "?";
}

DaemonCycle::DaemonCycle(std::vector<hal::JointGroup*> groups, const DaemonTunables& tunables,
                         rt::EventLog* events)
    : groups_(std::move(groups)),
      events_(events),
      supervisor_(events),
      tunables_(tunables),
      // Every buffer of the status gets the groups' names here, before the loop starts.
      status_(InitialStatus(groups_, tunables)) {
  if (groups_.size() > static_cast<std::size_t>(control::kMaxMonitoredGroups)) {
    throw std::invalid_argument(fmt::format("cubreachd: {} joint groups (at most {} supported)",
                                            groups_.size(), control::kMaxMonitoredGroups));
  }
  const std::vector<std::string> names = GroupNames(groups_);
  monitor_.Configure(tunables.safety, names);
  (void)Prepare(tunables);  // throws naming the group whose joints the limits leave no room
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    states_.emplace_back().Resize(groups_[g]->num_joints());
    hold_positions_.emplace_back(groups_[g]->num_joints(), 0.0);
    outputs_[g].Configure(groups_[g]->limits(), tunables.limits);
  }
  arm_group_ = head_group_ = groups_.size();
  last_command_.fill(hal::Status::kOk);
  read_status_.fill(hal::Status::kOk);
  written_.fill(hal::Status::kOk);
}

DaemonCycle::PreparedTunables DaemonCycle::Prepare(const DaemonTunables& tunables) const {
  control::FaultMonitor::Validate(tunables.safety);
  control::Controller::Validate(tunables.controller);
  PreparedTunables prepared;
  prepared.tunables = tunables;
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    try {
      prepared.limiters[g].Configure(groups_[g]->limits(), tunables.limits);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("group {}: {}", groups_[g]->name(), e.what()));
    }
  }
  return prepared;
}

std::uint64_t DaemonCycle::Retune(const DaemonTunables& tunables) {
  PreparedTunables prepared = Prepare(tunables);  // throws before anything is handed over
  const std::lock_guard lock(tunables_writer_mutex_);
  prepared.generation = next_generation_++;
  tunables_in_.Write(prepared);
  return prepared.generation;
}

void DaemonCycle::ApplyTunables(const PreparedTunables& prepared, std::uint64_t cycle) {
  tunables_ = prepared.tunables;
  monitor_.Retune(prepared.tunables.safety);
  // The new limits start from the last set-point, so a hold on its way keeps its course.
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    outputs_[g].mutable_limiter().TakeLimitsOf(prepared.limiters[g]);
  }
  // A hold already written is limited again: a wider margin pulls it into the new box.
  if (posture_ == Posture::kHold) converging_.fill(true);
  if (activities_ != nullptr) {
    activities_->Retune(prepared.tunables.controller);
  }
  tunables_generation_ = prepared.generation;
  tunables_cycle_ = cycle;
  if (events_ != nullptr) {
    events_->Post(log::Level::kInfo, "reload: tunables of generation {} in use from cycle {}",
                  prepared.generation, cycle);
  }
}

DaemonStatus DaemonCycle::InitialStatus(const std::vector<hal::JointGroup*>& groups,
                                        const DaemonTunables& tunables) {
  DaemonStatus initial;
  initial.safe_state = tunables.safety.safe_state;
  initial.tunables = tunables;
  initial.num_groups =
      static_cast<int>(std::min<std::size_t>(groups.size(), control::kMaxMonitoredGroups));
  for (int g = 0; g < initial.num_groups; ++g) {
    const std::string& name = groups[static_cast<std::size_t>(g)]->name();
    const std::size_t n = std::min(name.size(), control::kGroupNameSize - 1);
    std::copy_n(name.begin(), n, initial.groups[static_cast<std::size_t>(g)].name.begin());
  }
  return initial;
}

void DaemonCycle::Run(const rt::CycleInfo& cycle) {
  // Each phase's time, from the end of the one before (rt::MonotonicNanos: no allocation).
  const std::int64_t start_ns = rt::MonotonicNanos();
  std::int64_t mark_ns = start_ns;
  const auto end_phase = [&](CyclePhase phase) {
    const std::int64_t now_ns = rt::MonotonicNanos();
    phase_ns_[static_cast<std::size_t>(phase)] = now_ns - mark_ns;
    mark_ns = now_ns;
    return now_ns;
  };

  // --- tunables: a reload's, all at once, between two cycles.
  if (tunables_in_.Update()) ApplyTunables(tunables_in_.read_buffer(), cycle.cycle);
  dt_s_ = static_cast<double>(cycle.period_ns) * 1e-9;
  mark_ns = rt::MonotonicNanos();

  // --- read: every joint group, once.
  ReadGroups();
  end_phase(CyclePhase::kRead);

  // --- supervisor and fault monitor: the socket's requests (an acknowledgement of FAULT is
  // decided after this cycle's check: the fault is only left when its cause has gone), then
  // the monitor, FAULT forced in the cycle it trips.
  const bool stopping = shutdown_requested_.load(std::memory_order_acquire);
  const std::optional<RequestMessage> recovery = TakeRequests(cycle, stopping);
  MonitorFaults(cycle, recovery);
  // A group restored after an error rejoins by the command that acknowledged the fault.
  DriveLifecycle(cycle.cycle);
  end_phase(CyclePhase::kMonitor);

  // --- behaviour: one command per group (the safe state, a posture, the activity's
  // controller).
  RunBehaviour(cycle, stopping);
  end_phase(CyclePhase::kBehaviour);

  // --- limit: one limiter per group.
  LimitGroups();
  end_phase(CyclePhase::kLimit);

  // --- write: every group, once; then what the writes mean (a posture refused, the safe
  // state taken, the controller's set-points).
  WriteGroups();
  AfterWrite(cycle.cycle);
  end_phase(CyclePhase::kWrite);

  // --- step: a lock-step simulator advances one period; hardware returns at once.
  if (robot_ != nullptr) robot_->Step(cycle.period_ns);
  end_phase(CyclePhase::kStep);

  // --- telemetry: the joint-fault log, the status, the answers, the recorder.
  LogJointFaults(cycle.cycle);
  Publish(cycle.cycle);
  // Answered only now, so that whoever reads the answer finds this cycle's status (posture
  // commanded, transitions recorded) already published.
  for (std::size_t i = 0; i < num_answers_; ++i) (void)decisions_.TryPush(answers_[i]);
  num_answers_ = 0;
  const std::int64_t work_end_ns = end_phase(CyclePhase::kTelemetry);
  const control::TelemetryRecord* record =
      activities_ != nullptr ? activities_->last_record() : nullptr;
  for (std::size_t i = 0; i < num_observers_; ++i) {
    observers_[i]->Observe(cycle, *this, work_end_ns, record);
  }
  KeepPhaseTimes(cycle.cycle, start_ns, work_end_ns);
}

void DaemonCycle::AttachObserver(CycleObserver* observer) {
  if (num_observers_ == observers_.size()) {
    throw std::length_error(fmt::format("more than {} cycle observers", kMaxCycleObservers));
  }
  observers_[num_observers_++] = observer;
}

void DaemonCycle::KeepPhaseTimes(std::uint64_t cycle, std::int64_t start_ns,
                                 std::int64_t work_end_ns) {
  // The recorder's call belongs to the telemetry; the next cycle's status shows the whole.
  const std::int64_t end_ns = rt::MonotonicNanos();
  phase_ns_[static_cast<std::size_t>(CyclePhase::kTelemetry)] += end_ns - work_end_ns;
  PhaseTimes& t = phase_times_;
  t.valid = true;
  t.cycle = cycle;
  t.last_ns = phase_ns_;
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
    t.max_ns[p] = std::max(t.max_ns[p], t.last_ns[p]);
  }
  t.work_ns = end_ns - start_ns;
  t.work_max_ns = std::max(t.work_max_ns, t.work_ns);
}

void DaemonCycle::ReadGroups() {
  for (std::size_t g = 0; g < groups_.size(); ++g) read_status_[g] = groups_[g]->Read(&states_[g]);
}

std::optional<RequestMessage> DaemonCycle::TakeRequests(const rt::CycleInfo& cycle, bool stopping) {
  std::optional<RequestMessage> recovery;
  if (activities_ != nullptr) {
    // Babbling and training make them (the dataset file, the training thread); the
    // supervisor's guards read them from here, the activities' word being the truth.
    supervisor_.SetDatasetAvailable(activities_->has_dataset());
    supervisor_.SetModelAvailable(activities_->has_model());
  }
  RequestMessage request;
  while (requests_.TryPop(&request)) {
    const bool acknowledges =
        supervisor_.state() == SupervisorState::kFault &&
        (request.trigger == Trigger::kHold || request.trigger == Trigger::kIdle);
    if (cycle.wake_ns > request.expires_ns) {
      Answer(request, {false, supervisor_.state(), "expired before the loop took it"}, cycle.cycle);
      continue;
    }
    if (stopping) {
      Answer(request, {false, supervisor_.state(), "cubreachd is shutting down"}, cycle.cycle);
      continue;
    }
    if (acknowledges) {
      if (recovery) {
        // Decided now, the second would leave FAULT without the check.
        Answer(request, {false, SupervisorState::kFault, "another acknowledgement is pending"},
               cycle.cycle);
        continue;
      }
      recovery = request;
      monitor_.Reset();
      continue;
    }
    const Decision decision = supervisor_.Request(request.trigger, cycle.cycle);
    if (decision.accepted && request.trigger == Trigger::kBabble) babble_poses_ = request.count;
    if (decision.accepted && request.trajectory && decision.state == SupervisorState::kHold) {
      trajectory_handoff_.Update();  // written before the request was pushed
      trajectory_ = trajectory_handoff_.read_buffer();
      trajectory_pending_ = true;
    }
    Answer(request, decision, cycle.cycle);
  }
  return recovery;
}

void DaemonCycle::MonitorFaults(const rt::CycleInfo& cycle,
                                const std::optional<RequestMessage>& recovery) {
  control::FaultMonitorInputs inputs;
  inputs.joints = states_;
  inputs.vision_required = supervisor_.state() == SupervisorState::kReaching;
  // Without activities there is no vision: a reach would fault at once rather than run blind.
  inputs.vision_age_s = activities_ != nullptr ? activities_->vision_age_s()
                                               : std::numeric_limits<double>::infinity();
  if (activities_ != nullptr) inputs.model_output = activities_->model_output();
  // The loop learns that a cycle overran when the next one starts late.
  inputs.overrun = cycle.missed_periods > 0;
  inputs.now_ns = cycle.wake_ns;
  const bool was_faulted = monitor_.faulted();
  if (monitor_.Check(cycle.cycle, inputs)) {
    if (!was_faulted) PostFault(cycle.cycle);
    last_fault_ = monitor_.fault();
    if (recovery) {
      Answer(*recovery, {false, SupervisorState::kFault, "the fault persists"}, cycle.cycle);
    }
    supervisor_.OnFault(monitor_.fault().cause, cycle.cycle);
  } else if (recovery) {
    Answer(*recovery, supervisor_.Request(recovery->trigger, cycle.cycle), cycle.cycle);
  }
}

void DaemonCycle::RunBehaviour(const rt::CycleInfo& cycle, bool stopping) {
  commands_.fill({});
  by_posture_.fill(false);
  activity_cycled_ = false;
  if (stopping) {
    RunShutdown();
  } else if (supervisor_.state() != postured_state_) {
    CommandPosture(supervisor_.state(), cycle.cycle);
    if (activities_ != nullptr) activities_->Enter(supervisor_.state(), babble_poses_);
    RunActivity(cycle);
  } else if (InActivity()) {
    RunActivity(cycle);
  } else {
    // A busy bus (the CAN backend while a non-real-time request holds it) takes the command
    // at a later cycle, and a hold cut by the speed limit goes on towards its target.
    ContinuePosture();
  }
  if (!stopping) FollowTrajectory(cycle);
}

void DaemonCycle::FollowTrajectory(const rt::CycleInfo& cycle) {
  const bool holding = supervisor_.state() == SupervisorState::kHold && posture_ == Posture::kHold;
  bool restart = false;
  if (std::exchange(trajectory_pending_, false) && holding) {
    // From where the joints are (as a new hold starts), so that nothing jumps.
    StartPosture(Posture::kHold);
    const std::vector<double>& from = hold_positions_[trajectory_.group];
    for (std::size_t k = 0; k < trajectory_.num_joints; ++k) {
      trajectory_from_[k] = from[trajectory_.joints[k]];
    }
    trajectory_start_ns_ =
        cycle.deadline_ns + static_cast<std::int64_t>(std::llround(trajectory_.start_in_s * 1e9));
    trajectory_active_ = true;
    ++trajectories_started_;
    restart = true;
  }
  if (!trajectory_active_) return;
  if (!holding || postured_state_ != SupervisorState::kHold) {
    trajectory_active_ = false;  // another state's posture took over
    return;
  }
  const double t_s = static_cast<double>(cycle.deadline_ns - trajectory_start_ns_) * 1e-9;
  std::vector<double>& target = hold_positions_[trajectory_.group];
  for (std::size_t k = 0; k < trajectory_.num_joints; ++k) {
    target[trajectory_.joints[k]] = TrajectoryPosition(trajectory_, k, trajectory_from_[k], t_s);
  }
  CommandGroup(trajectory_.group, restart);
  // Past the last point: the hold keeps its position (ContinuePosture while the limiter
  // still cuts the way there).
  if (t_s >= trajectory_.time_s[trajectory_.num_points - 1]) trajectory_active_ = false;
}

void DaemonCycle::LimitGroups() {
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    (void)outputs_[g].Limit(commands_[g], states_[g], dt_s_);
  }
}

void DaemonCycle::WriteGroups() {
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    written_[g] = outputs_[g].Write(commands_[g], groups_[g]);
  }
}

void DaemonCycle::AfterWrite(std::uint64_t cycle) {
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (!by_posture_[g]) continue;
    last_command_[g] = written_[g];
    // The hold's set-point still on its way (cut by the speed limit) into the allowed box.
    converging_[g] = written_[g] == hal::Status::kOk && outputs_[g].report().velocity_clamped != 0;
  }
  if (std::exchange(posture_started_, false) && events_ != nullptr) {
    int refused = 0;
    for (std::size_t g = 0; g < groups_.size(); ++g) refused += RefusedPosture(last_command_[g]);
    if (refused > 0) {
      events_->Post(log::Level::kError,
                    "posture command refused by {} of {} joint groups at cycle {}", refused,
                    groups_.size(), cycle);
    }
  }
  if (shutdown_started_) FinishShutdown(cycle);
  if (activity_cycled_ && arm_group_ < groups_.size() && head_group_ < groups_.size()) {
    activities_->Publish(control::ControllerWriteOf(outputs_[arm_group_], written_[arm_group_],
                                                    outputs_[head_group_], written_[head_group_]));
  }
}

void DaemonCycle::LogJointFaults(std::uint64_t cycle) {
  // Every change of the flags is logged, also those after a fault latched.
  hal::FaultMask faults = hal::kNoFault;
  for (const hal::JointState& state : states_) faults |= state.any_fault();
  if (faults == reported_faults_) return;
  if (events_ != nullptr) {
    std::array<char, 96> names;
    events_->Post(log::Level::kWarn, "joint faults changed to {} at cycle {}",
                  hal::DescribeFaults(faults, names), static_cast<double>(cycle));
  }
  reported_faults_ = faults;
}

void DaemonCycle::DriveLifecycle(std::uint64_t cycle) {
  const SupervisorState state = supervisor_.state();
  const bool acknowledged =
      lifecycle_state_ == SupervisorState::kFault && state != SupervisorState::kFault;
  lifecycle_state_ = state;
  if (!acknowledged) return;
  // A group that came back from an error (hal/lifecycle.h: a board heard again and configured
  // again by the backend, off this thread) rejoins only now, by the command that acknowledged
  // the fault, which the monitor let through only once no joint faults. Activate starts its
  // set-points from the measured positions; the posture commanded next in this cycle holds
  // those same positions (StartPosture), so nothing jumps.
  for (hal::JointGroup* group : groups_) {
    if (group->lifecycle() != hal::Lifecycle::kInactive) continue;
    const hal::Status status = group->Activate();
    // Not enabled or locked: logged at start (main.cc), and it takes no posture either.
    if (events_ == nullptr || status == hal::Status::kNotEnabled ||
        status == hal::Status::kUnsupported) {
      continue;
    }
    if (status == hal::Status::kOk) {
      events_->Post(log::Level::kInfo, "joint group {} activated again at cycle {}",
                    std::string_view(group->name()), cycle);
    } else {
      events_->Post(log::Level::kError, "joint group {} not activated at cycle {}: {}",
                    std::string_view(group->name()), cycle,
                    std::string_view(hal::ToString(status)));
    }
  }
}

void DaemonCycle::AttachActivities(ActivityRunner* runner) {
  activities_ = runner;
  // The groups its controller commands, by the names the activities take them by.
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (groups_[g]->name() == hal::kRightArm) arm_group_ = g;
    if (groups_[g]->name() == hal::kHead) head_group_ = g;
  }
  // Whatever commands the arm (the activities, a posture, a trajectory), the guard checks it.
  if (arm_group_ < groups_.size()) {
    outputs_[arm_group_].SetGuard(runner != nullptr ? runner->workspace_guard() : nullptr);
  }
}

void DaemonCycle::RunActivity(const rt::CycleInfo& cycle) {
  if (activities_ == nullptr || !InActivity()) return;
  const bool has_groups = arm_group_ < groups_.size() && head_group_ < groups_.size();
  control::ControllerInputs in;
  in.now_ns = cycle.wake_ns;
  in.dt_s = dt_s_;
  if (has_groups) {
    in.arm = &states_[arm_group_];
    in.head = &states_[head_group_];
    in.read_status = read_status_[arm_group_] != hal::Status::kOk ? read_status_[arm_group_]
                                                                  : read_status_[head_group_];
    in.arm_limiter = &outputs_[arm_group_].limiter();
    in.head_limiter = &outputs_[head_group_].limiter();
  }
  activity_commands_ = {};
  const ActivityEnd end = activities_->Cycle(cycle, supervisor_.state(), in, &activity_commands_);
  activity_cycled_ = true;
  // The controller's set-points for the arm and the head; a posture started below (the
  // activity ended) takes their place.
  if (has_groups && activity_commands_.commanding) {
    commands_[arm_group_] = control::ControllerCommandOf(activity_commands_, true);
    commands_[head_group_] = control::ControllerCommandOf(activity_commands_, false);
  }
  Trigger done = Trigger::kReachDone;
  switch (end) {
    case ActivityEnd::kNone:
      return;
    case ActivityEnd::kReachSucceeded:
    case ActivityEnd::kReachFailed:
      // A reach that ended (either way) holds where it ended.
      last_reach_ = end;
      last_reach_cycle_ = cycle.cycle;
      break;
    case ActivityEnd::kBabblingDone:
      done = Trigger::kBabblingDone;
      break;
    case ActivityEnd::kTrainingDone:
      done = Trigger::kTrainingDone;
      break;
    case ActivityEnd::kTrainingFailed:
      done = Trigger::kTrainingFailed;
      break;
  }
  (void)supervisor_.Request(done, cycle.cycle);
  if (supervisor_.state() != postured_state_) {
    CommandPosture(supervisor_.state(), cycle.cycle);
    activities_->Enter(supervisor_.state(), 0);
  }
}

void DaemonCycle::Answer(const RequestMessage& request, const Decision& decision,
                         std::uint64_t cycle) {
  ++requests_decided_;
  // At most one answer per request popped, and the ring holds fewer requests than answers_.
  // A full decision ring means the socket side stopped reading; its Decide times out.
  if (num_answers_ < answers_.size()) answers_[num_answers_++] = {request.id, decision, cycle};
}

void DaemonCycle::CommandPosture(SupervisorState state, std::uint64_t cycle) {
  postured_state_ = state;
  const Posture safe = monitor_.config().safe_state == control::SafeStateAction::kHold
                           ? Posture::kHold
                           : Posture::kIdle;
  switch (state) {
    case SupervisorState::kFault:
      StartPosture(safe);
      break;
    case SupervisorState::kHold:
    case SupervisorState::kReady:
    case SupervisorState::kTraining:  // in the background; the arm waits where it is
      StartPosture(Posture::kHold);
      break;
    case SupervisorState::kIdle:
      StartPosture(Posture::kIdle);
      break;
    default:
      // The activities' controller commands the arm and the head (activities.h).
      posture_ = Posture::kNone;
      return;
  }
  (void)cycle;
  posture_started_ = true;  // its refusals are counted after the write phase (AfterWrite)
}

void DaemonCycle::StartPosture(Posture posture) {
  posture_ = posture;
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (posture == Posture::kHold) {
      // The target is the positions measured this cycle, taken once: re-reading them every
      // cycle would let a sagging arm drag its own set-point down. The limiter starts from
      // them too, so that the hold does not jump: a joint beyond the allowed box is brought
      // into it at the speed limit over the next cycles.
      std::copy(states_[g].position.begin(), states_[g].position.end(), hold_positions_[g].begin());
    }
    CommandGroup(g, /*restart=*/posture == Posture::kHold);
  }
}

void DaemonCycle::RunShutdown() {
  if (!shutdown_started_) {
    shutdown_started_ = true;
    // The safe state, whatever the supervisor's state; it stays until the loop stops.
    StartPosture(monitor_.config().safe_state == control::SafeStateAction::kHold ? Posture::kHold
                                                                                 : Posture::kIdle);
  } else {
    ContinuePosture();
    ++shutdown_cycles_;
  }
}

void DaemonCycle::FinishShutdown(std::uint64_t cycle) {
  if (shutdown_done_.load(std::memory_order_relaxed)) return;
  int busy = 0;
  int taken = 0;
  int movable = 0;  // locked groups take no posture
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    busy += last_command_[g] == hal::Status::kBusy;
    taken += last_command_[g] == hal::Status::kOk;
    movable += last_command_[g] != hal::Status::kUnsupported;
  }
  if (busy > 0 && shutdown_cycles_ < kShutdownRetryCycles) return;
  if (events_ != nullptr) {
    const char* format =
        monitor_.config().safe_state == control::SafeStateAction::kHold
            ? "shutdown at cycle {}: the arm to its safe state (hold), taken by {} of {} joint "
              "groups"
            : "shutdown at cycle {}: the arm to its safe state (idle), taken by {} of {} joint "
              "groups";
    events_->Post(taken == movable ? log::Level::kInfo : log::Level::kError, format, cycle, taken,
                  movable);
  }
  shutdown_done_.store(true, std::memory_order_release);
}

void DaemonCycle::ContinuePosture() {
  if (posture_ == Posture::kNone) return;
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (last_command_[g] == hal::Status::kBusy ||
        (last_command_[g] == hal::Status::kOk && converging_[g])) {
      CommandGroup(g, /*restart=*/false);
    }
  }
}

void DaemonCycle::CommandGroup(std::size_t g, bool restart) {
  // Carried out by the limit and write phases: the hold's target clamped to the joints'
  // limits (less the margin) and to the speed limit, from the measured positions when it
  // starts, so that it does not jump (a joint beyond the allowed box is brought into it at
  // the speed limit over the next cycles). A locked group (the simulator's torso) takes no
  // posture (kUnsupported); it is not refusing one.
  by_posture_[g] = true;
  control::GroupCommand& command = commands_[g];
  command = {};
  if (posture_ == Posture::kIdle) {
    command.kind = control::GroupCommand::Kind::kIdle;
    return;
  }
  command.kind = control::GroupCommand::Kind::kPositions;
  command.mode = hal::ControlMode::kPosition;
  command.restart = restart;
  command.target = hold_positions_[g];
}

void DaemonCycle::PostFault(std::uint64_t cycle) {
  if (events_ == nullptr) return;
  const control::FaultRecord& f = monitor_.fault();
  const char* format = FaultEventFormat(f.cause);
  switch (f.cause) {
    case control::FaultCause::kJointFault: {
      const auto g = static_cast<std::size_t>(f.group);
      const auto j = static_cast<std::size_t>(f.joint);
      const bool known = g < groups_.size() && j < groups_[g]->num_joints();
      std::array<char, 96> flags;
      events_->Post(log::Level::kError, format, cycle,
                    known ? std::string_view(groups_[g]->name()) : std::string_view("?"), f.joint,
                    known ? std::string_view(groups_[g]->joint_names()[j]) : std::string_view("?"),
                    hal::DescribeFaults(f.mask, flags));
      break;
    }
    case control::FaultCause::kNone:
      events_->Post(log::Level::kError, format, cycle);
      break;
    default:
      events_->Post(log::Level::kError, format, cycle, f.value);
      break;
  }
}

void DaemonCycle::Publish(std::uint64_t cycle) {
  DaemonStatus& s = status_.write_buffer();
  s.running = true;
  s.cycle = cycle;
  s.state = supervisor_.state();
  s.fault = monitor_.fault();
  s.last_fault = last_fault_;
  s.overrun_run = monitor_.overrun_run();
  s.safe_state = tunables_.safety.safe_state;
  s.tunables = tunables_;
  s.tunables_generation = tunables_generation_;
  s.tunables_cycle = tunables_cycle_;
  s.stopping = shutdown_started_;
  s.trajectory_active = trajectory_active_;
  s.trajectories_started = trajectories_started_;
  s.num_recent_transitions = supervisor_.RecentTransitions(s.transitions);
  s.num_transitions = supervisor_.num_transitions();
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    s.groups[g].faults = states_[g].any_fault();
    s.groups[g].mode = groups_[g]->control_mode();
    s.groups[g].last_command = last_command_[g];
    s.groups[g].enabled = groups_[g]->enabled();
    s.groups[g].lifecycle = groups_[g]->lifecycle();
  }
  s.requests_decided = requests_decided_;
  s.phases = phase_times_;
  s.has_activities = activities_ != nullptr;
  if (activities_ != nullptr) {
    s.controller = activities_->controller_status();
    s.vision_age_s = activities_->vision_age_s();
  }
  s.last_reach = last_reach_;
  s.last_reach_cycle = last_reach_cycle_;
  status_.Publish();
}

std::uint64_t DaemonCycle::Submit(Trigger trigger, std::chrono::nanoseconds expiry,
                                  std::int64_t count, bool trajectory) {
  const std::uint64_t id = next_request_id_++;
  const std::int64_t now = rt::MonotonicNanos();
  const std::int64_t expires = expiry.count() >= std::numeric_limits<std::int64_t>::max() - now
                                   ? std::numeric_limits<std::int64_t>::max()
                                   : now + expiry.count();
  return requests_.TryPush({id, trigger, expires, count, trajectory}) ? id : 0;
}

std::optional<DecisionMessage> DaemonCycle::TakeDecision(std::uint64_t id) {
  DecisionMessage message;
  while (decisions_.TryPop(&message)) {
    if (message.id == id) return message;
  }
  return std::nullopt;
}

std::optional<DecisionMessage> DaemonCycle::Decide(Trigger trigger,
                                                   std::chrono::milliseconds timeout,
                                                   std::int64_t count, bool trajectory) {
  const std::uint64_t id = Submit(trigger, timeout, count, trajectory);
  if (id == 0) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (auto decision = TakeDecision(id)) return decision;
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}

DaemonStatus DaemonCycle::status() {
  const std::lock_guard lock(status_reader_mutex_);
  status_.Update();
  return status_.read_buffer();
}

bool RefusedPosture(hal::Status status) {
  return status != hal::Status::kOk && status != hal::Status::kUnsupported;
}

HandleResult DaemonCycle::Handle(const Request& request, std::chrono::milliseconds timeout) {
  HandleResult reply;
  reply.id = request.id;
  const auto refuse = [&reply](std::string error) {
    reply.kind = HandleResult::Kind::kError;
    reply.error = std::move(error);
    return reply;
  };
  switch (request.command) {
    case Command::kStatus:
      reply.kind = HandleResult::Kind::kStatus;
      reply.status = status();
      return reply;
    case Command::kBabble:
    case Command::kTrain:
    case Command::kTrack:
    case Command::kReach:
      if (activities_ == nullptr) {
        return refuse(
            fmt::format("'{}' needs the activities: a robot with right_arm and "
                        "head groups, vision (vision.colors, vision.objects) and "
                        "for babbling a dataset (model.dataset)",
                        ToString(request.command)));
      }
      if (request.command == Command::kReach) {
        std::string error;
        if (!activities_->SetReachTarget(request, &error)) {
          return refuse("reach pose refused: " + error);
        }
        if (request.target == ReachTarget::kBall || request.target == ReachTarget::kPoint) {
          const DaemonStatus now = status();
          control::ControllerStatus target = now.controller;
          if (request.target == ReachTarget::kPoint) {  // predicted as a ball there
            target.ball_known = true;
            target.p_RootBall = request.point;
          }
          if (!activities_->PredictBallReach(target, now.tunables.controller.servo, &error)) {
            return refuse("reach refused: " + error);
          }
        }
      }
      [[fallthrough]];
    case Command::kHold:
    case Command::kIdle:
    case Command::kTrajectory: {
      const bool trajectory = request.command == Command::kTrajectory;
      if (trajectory) {
        const DaemonStatus now = status();
        if (now.state == SupervisorState::kFault) {
          return refuse("trajectory refused in FAULT: acknowledge the fault first (hold or idle)");
        }
        TrajectoryGoal& goal = trajectory_handoff_.write_buffer();
        const std::string why = ValidateTrajectory(request, groups_, now.tunables.limits, &goal);
        if (!why.empty()) return refuse("trajectory refused: " + why);
        trajectory_handoff_.Publish();
      }
      const Trigger trigger = TriggerOf(request.command);
      const std::optional<DecisionMessage> answer =
          Decide(trigger, timeout, request.poses.value_or(0), trajectory);
      if (!answer) return refuse("the control loop did not answer");
      reply.status = status();
      const Decision& d = answer->decision;
      if (!d.accepted) {
        std::string message = fmt::format("{} refused in {}: {}", ToString(request.command),
                                          ToString(d.state), d.reason);
        if (reply.status.fault.faulted())
          message += fmt::format(" ({})", reply.status.fault.text());
        return refuse(std::move(message));
      }
      reply.kind = HandleResult::Kind::kDecision;
      reply.decision = *answer;
      return reply;
    }
    case Command::kShutdown:
      // Replied to before the loop acts: the socket writes this reply before it next polls,
      // and the daemon stops the socket only after the loop has stopped.
      RequestShutdown();
      reply.kind = HandleResult::Kind::kShutdown;
      reply.status = status();
      return reply;
    default:
      return refuse(
          fmt::format("'{}' is not available in this version of cubreachd (the "
                      "daemon serves status, babble, train, track, reach, "
                      "hold, idle, record, ball, reload and shutdown)",
                      ToString(request.command)));
  }
}

}  // namespace cubreach::daemon
