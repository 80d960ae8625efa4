#include "apps/cubreachd/daemon_cycle.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>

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
  limiters_ = Prepare(tunables).limiters;
  for (hal::JointGroup* g : groups_) {
    states_.emplace_back().Resize(g->num_joints());
    hold_positions_.emplace_back(g->num_joints(), 0.0);
    setpoints_.emplace_back(g->num_joints(), 0.0);
  }
  last_command_.fill(hal::Status::kOk);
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
  for (std::size_t g = 0; g < groups_.size(); ++g) limiters_[g].TakeLimitsOf(prepared.limiters[g]);
  // A hold already written is limited again: a wider margin pulls it into the new box.
  if (posture_ == Posture::kHold) converging_.fill(true);
  if (activities_ != nullptr) {
    activities_->Retune(prepared.tunables.controller, prepared.tunables.limits);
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
  // Between cycles: a reload's tunables, all at once.
  if (tunables_in_.Update()) ApplyTunables(tunables_in_.read_buffer(), cycle.cycle);
  dt_s_ = static_cast<double>(cycle.period_ns) * 1e-9;
  for (std::size_t g = 0; g < groups_.size(); ++g) groups_[g]->Read(&states_[g]);
  const bool stopping = shutdown_requested_.load(std::memory_order_acquire);

  // A command that acknowledges a FAULT is decided after this cycle's check: the fault is
  // only left when its cause has gone.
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
    Answer(request, decision, cycle.cycle);
  }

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

  if (stopping) {
    RunShutdown(cycle.cycle);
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
  Publish(cycle.cycle);
  // Answered only now, so that whoever reads the answer finds this cycle's status (posture
  // commanded, transitions recorded) already published.
  for (std::size_t i = 0; i < num_answers_; ++i) (void)decisions_.TryPush(answers_[i]);
  num_answers_ = 0;
}

void DaemonCycle::AttachActivities(ActivityRunner* runner) {
  activities_ = runner;
}

void DaemonCycle::RunActivity(const rt::CycleInfo& cycle) {
  if (activities_ == nullptr || !InActivity()) return;
  const ActivityEnd end = activities_->Cycle(cycle, supervisor_.state());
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
  if (events_ != nullptr) {
    int refused = 0;
    for (std::size_t g = 0; g < groups_.size(); ++g) refused += RefusedPosture(last_command_[g]);
    if (refused > 0) {
      events_->Post(log::Level::kError,
                    "posture command refused by {} of {} joint groups at cycle {}", refused,
                    groups_.size(), cycle);
    }
  }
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
      (void)limiters_[g].Reset(states_[g].position);
    }
    CommandGroup(g);
  }
}

void DaemonCycle::RunShutdown(std::uint64_t cycle) {
  if (!shutdown_started_) {
    shutdown_started_ = true;
    // The safe state, whatever the supervisor's state; it stays until the loop stops.
    StartPosture(monitor_.config().safe_state == control::SafeStateAction::kHold ? Posture::kHold
                                                                                 : Posture::kIdle);
  } else {
    ContinuePosture();
    ++shutdown_cycles_;
  }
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
      CommandGroup(g);
    }
  }
}

void DaemonCycle::CommandGroup(std::size_t g) {
  hal::JointGroup& group = *groups_[g];
  converging_[g] = false;
  // A locked group (the simulator's torso) takes no posture; it is not refusing one.
  if (!group.SupportsMode(posture_ == Posture::kIdle ? hal::ControlMode::kIdle
                                                     : hal::ControlMode::kPosition)) {
    last_command_[g] = hal::Status::kUnsupported;
    return;
  }
  if (posture_ == Posture::kIdle) {
    last_command_[g] = group.SetControlMode(hal::ControlMode::kIdle);
    return;
  }
  hal::Status status = hal::Status::kOk;
  if (group.control_mode() != hal::ControlMode::kPosition) {
    status = group.SetControlMode(hal::ControlMode::kPosition);
  }
  if (status == hal::Status::kOk) {
    // Clamped to the joints' limits (less the margin) and to the speed limit.
    const control::LimitReport report =
        limiters_[g].Limit(hold_positions_[g], dt_s_, setpoints_[g]);
    if (report.rejected && !limiters_[g].has_last()) {
      // Not a single finite measurement to hold: nothing safe to write.
      status = hal::Status::kInvalidArgument;
    } else {
      status = group.WritePositions(setpoints_[g]);
      converging_[g] = report.velocity_clamped != 0;
    }
  }
  last_command_[g] = status;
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
  s.num_recent_transitions = supervisor_.RecentTransitions(s.transitions);
  s.num_transitions = supervisor_.num_transitions();
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    s.groups[g].faults = states_[g].any_fault();
    s.groups[g].mode = groups_[g]->control_mode();
    s.groups[g].last_command = last_command_[g];
    s.groups[g].enabled = groups_[g]->enabled();
  }
  s.requests_decided = requests_decided_;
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
                                  std::int64_t count) {
  const std::uint64_t id = next_request_id_++;
  const std::int64_t now = rt::MonotonicNanos();
  const std::int64_t expires = expiry.count() >= std::numeric_limits<std::int64_t>::max() - now
                                   ? std::numeric_limits<std::int64_t>::max()
                                   : now + expiry.count();
  return requests_.TryPush({id, trigger, expires, count}) ? id : 0;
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
                                                   std::int64_t count) {
  const std::uint64_t id = Submit(trigger, timeout, count);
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
        if (!activities_->SetReachTarget(request.target, request.file, &error)) {
          return refuse("reach pose refused: " + error);
        }
      }
      [[fallthrough]];
    case Command::kHold:
    case Command::kIdle: {
      const Trigger trigger = TriggerOf(request.command);
      const std::optional<DecisionMessage> answer =
          Decide(trigger, timeout, request.poses.value_or(0));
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
