#include "apps/cubreachd/daemon_cycle.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "core/config_schema.h"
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

// A group's answer to a posture: kUnsupported is a locked group (the simulator's torso),
// which takes no posture and refuses none.
bool RefusedPosture(hal::Status status) {
  return status != hal::Status::kOk && status != hal::Status::kUnsupported;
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

template <std::size_t N>
std::array<double, N> Degrees(const std::array<double, N>& radians) {
  std::array<double, N> degrees;
  for (std::size_t i = 0; i < N; ++i) degrees[i] = radians[i] * 180.0 / std::numbers::pi;
  return degrees;
}

nlohmann::json ActivityToJson(const DaemonStatus& s) {
  const control::ControllerStatus& c = s.controller;
  nlohmann::json ball = nullptr;
  if (c.ball_known) {
    ball = {{"p_root_m", c.p_RootBall}, {"spread_m", c.ball_spread_m}, {"frames", c.ball_frames}};
  }
  return {{"mode", control::ToString(c.mode)},
          {"phase", control::ToString(c.phase)},
          {"outcome", control::ToString(c.outcome)},
          {"gaze", control::ToString(c.gaze)},
          {"servo",
           {{"status", control::ToString(c.servo)},
            {"error_px", c.servo_error_px},
            {"rms_px", c.servo_rms_px},
            {"steps", c.servo_steps},
            {"elapsed_s", c.servo_elapsed_s}}},
          {"ball", std::move(ball)},
          {"frames", c.frames},
          {"vision_age_s", std::isfinite(s.vision_age_s) ? nlohmann::json(s.vision_age_s)
                                                         : nlohmann::json(nullptr)},
          {"last_reach", ToString(s.last_reach)},
          {"last_reach_cycle", s.last_reach_cycle},
          {"arm_deg", Degrees(c.arm)},
          {"head_deg", Degrees(c.head)}};
}

// A config section as JSON: scalars that read as JSON (numbers, booleans) are that, names
// stay strings.
nlohmann::json YamlToJson(const YAML::Node& node) {
  if (node.IsMap()) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& entry : node) out[entry.first.as<std::string>()] = YamlToJson(entry.second);
    return out;
  }
  if (node.IsSequence()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& element : node) out.push_back(YamlToJson(element));
    return out;
  }
  if (!node.IsScalar()) return nullptr;
  const std::string& text = node.Scalar();
  return nlohmann::json::accept(text) ? nlohmann::json::parse(text) : nlohmann::json(text);
}

nlohmann::json ControllerTunablesToJson(const control::ControllerTunables& t) {
  return {{"servo", YamlToJson(config::Codec<control::ServoConfig>::Dump(t.servo))},
          {"gaze", YamlToJson(config::Codec<control::GazeConfig>::Dump(t.gaze))},
          {"max_fit_rms_px", t.max_fit_rms_px},
          {"max_border_fraction", t.max_border_fraction},
          {"max_marker_border_fraction", t.max_marker_border_fraction},
          {"min_marker_area_px", t.min_marker_area_px},
          {"retarget_m", t.retarget_m},
          {"retarget_min_fill", t.retarget_min_fill},
          {"retarget_hand_clearance_px", t.retarget_hand_clearance_px}};
}

nlohmann::json FaultToJson(const control::FaultRecord& fault) {
  if (!fault.faulted()) return nullptr;
  return {{"cause", control::ToString(fault.cause)},
          {"description", std::string(fault.text())},
          {"cycle", fault.cycle},
          {"time_ns", fault.time_ns},
          {"previous_cycle_ns", fault.previous_cycle_ns}};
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

  DriveLifecycle(cycle.cycle);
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

nlohmann::json DaemonCycle::Handle(const Request& request, std::chrono::milliseconds timeout) {
  switch (request.command) {
    case Command::kStatus:
      return OkReply(request.id, StatusToJson(status()));
    case Command::kBabble:
    case Command::kTrain:
    case Command::kTrack:
    case Command::kReach:
      if (activities_ == nullptr) {
        return ErrorReply(request.id,
                          fmt::format("'{}' needs the activities: a robot with right_arm and "
                                      "head groups, vision (vision.colors, vision.objects) and "
                                      "for babbling a dataset (model.dataset)",
                                      ToString(request.command)));
      }
      if (request.command == Command::kReach) {
        std::string error;
        if (!activities_->SetReachTarget(request.target, request.file, &error)) {
          return ErrorReply(request.id, "reach pose refused: " + error);
        }
      }
      [[fallthrough]];
    case Command::kHold:
    case Command::kIdle: {
      const Trigger trigger = TriggerOf(request.command);
      const std::optional<DecisionMessage> answer =
          Decide(trigger, timeout, request.poses.value_or(0));
      if (!answer) return ErrorReply(request.id, "the control loop did not answer");
      const DaemonStatus s = status();
      const Decision& d = answer->decision;
      if (!d.accepted) {
        std::string message = fmt::format("{} refused in {}: {}", ToString(request.command),
                                          ToString(d.state), d.reason);
        if (s.fault.faulted()) message += fmt::format(" ({})", s.fault.text());
        return ErrorReply(request.id, message);
      }
      nlohmann::json result = {{"state", ToString(d.state)}, {"cycle", answer->cycle}};
      if (*d.reason != '\0') result["note"] = d.reason;
      // Accepted is not obeyed: say which groups refused the posture (not powered, faulted).
      nlohmann::json refused = nlohmann::json::array();
      for (int g = 0; g < s.num_groups; ++g) {
        const GroupStatus& group = s.groups[static_cast<std::size_t>(g)];
        if (!RefusedPosture(group.last_command)) continue;
        refused.push_back({{"group", std::string(group.name.data())},
                           {"status", hal::ToString(group.last_command)}});
      }
      if (!refused.empty()) result["posture_refused"] = std::move(refused);
      return OkReply(request.id, std::move(result));
    }
    case Command::kShutdown:
      // Replied to before the loop acts: the socket writes this reply before it next polls,
      // and the daemon stops the socket only after the loop has stopped.
      RequestShutdown();
      return OkReply(request.id,
                     {{"stopping", true}, {"safe_state", control::ToString(status().safe_state)}});
    default:
      return ErrorReply(request.id,
                        fmt::format("'{}' is not available in this version of cubreachd (the "
                                    "daemon serves status, babble, train, track, reach, "
                                    "hold, idle, record, ball, reload and shutdown)",
                                    ToString(request.command)));
  }
}

nlohmann::json StatusToJson(const DaemonStatus& s) {
  nlohmann::json transitions = nlohmann::json::array();
  for (std::size_t i = 0; i < s.num_recent_transitions; ++i) {
    const Transition& t = s.transitions[i];
    nlohmann::json entry = {{"from", ToString(t.from)},
                            {"to", ToString(t.to)},
                            {"cause", ToString(t.trigger)},
                            {"cycle", t.cycle}};
    if (t.trigger == Trigger::kFault) entry["fault"] = control::ToString(t.fault_cause);
    transitions.push_back(std::move(entry));
  }
  nlohmann::json groups = nlohmann::json::array();
  for (int g = 0; g < s.num_groups; ++g) {
    const GroupStatus& group = s.groups[static_cast<std::size_t>(g)];
    groups.push_back({{"name", std::string(group.name.data())},
                      {"faults", hal::DescribeFaults(group.faults)},
                      {"mode", hal::ToString(group.mode)},
                      {"enabled", group.enabled},
                      {"last_command", hal::ToString(group.last_command)}});
  }
  const control::FaultMonitorConfig& safety = s.tunables.safety;
  const control::SetpointLimiterConfig& limits = s.tunables.limits;
  nlohmann::json tunables = {{"generation", s.tunables_generation},
                             {"since_cycle", s.tunables_cycle},
                             {"safety",
                              {{"max_vision_age_s", safety.max_vision_age_s},
                               {"overrun_streak", safety.overrun_streak},
                               {"model_output_bound", safety.model_output_bound},
                               {"safe_state", control::ToString(safety.safe_state)}}},
                             {"limits",
                              {{"position_margin_deg", limits.position_margin_deg},
                               {"velocity_fraction", limits.velocity_fraction},
                               {"max_velocity_deg_s", limits.max_velocity_deg_s}}},
                             {"controller", ControllerTunablesToJson(s.tunables.controller)}};
  return {{"running", s.running},
          {"stopping", s.stopping},
          {"cycle", s.cycle},
          {"state", ToString(s.state)},
          {"fault", FaultToJson(s.fault)},
          {"last_fault", FaultToJson(s.last_fault)},
          {"safe_state", control::ToString(s.safe_state)},
          {"overrun_run", s.overrun_run},
          {"tunables", std::move(tunables)},
          {"transitions", std::move(transitions)},
          {"num_transitions", s.num_transitions},
          {"groups", std::move(groups)},
          {"activity", s.has_activities ? ActivityToJson(s) : nlohmann::json(nullptr)}};
}

}  // namespace cubreach::daemon
