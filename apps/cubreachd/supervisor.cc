#include "apps/cubreachd/supervisor.h"

#include <algorithm>
#include <string>

namespace cubreach::daemon {

namespace {

using S = SupervisorState;
using T = Trigger;

enum class Guard : std::uint8_t { kNone, kDataset, kModel };

// One cell of the transition table: a transition to `to` (when `to` is the current state
// too, an accepted request that changes nothing), or a refusal with its reason.
struct Rule {
  bool accepted{false};
  S to{S::kIdle};
  Guard guard{Guard::kNone};
  const char* reason{""};
};

constexpr Rule Go(S to, Guard guard = Guard::kNone) {
  return {true, to, guard, ""};
}
constexpr Rule Stay(S state, const char* note) {
  return {true, state, Guard::kNone, note};
}
constexpr Rule No(const char* reason) {
  return {false, S::kIdle, Guard::kNone, reason};
}

constexpr const char* kNoBabbling = "no babbling is running";
constexpr const char* kNoTraining = "no training is running";
constexpr const char* kNoReach = "no reach is running";
constexpr const char* kBabblingBusy = "babbling is running: hold or idle first";
constexpr const char* kTrainingBusy =
    "training is running in the background: wait for it, or hold or idle to abandon it";
constexpr const char* kTrackingBusy = "tracking is running: hold or idle first";
constexpr const char* kReachingBusy = "reaching is running: hold or idle first";
constexpr const char* kInFault = "in FAULT: acknowledge it with hold or idle first";

// Rows: the current state; columns: the triggers kBabble … kReachDone (kFault is not a
// request: OnFault forces FAULT from every state).
constexpr int kNumRequestTriggers = kNumTriggers - 1;
constexpr std::array<std::array<Rule, kNumRequestTriggers>, kNumSupervisorStates> kTable{{
    // kIdle
    {Go(S::kBabbling), Go(S::kTraining, Guard::kDataset), Go(S::kTracking),
     Go(S::kReaching, Guard::kModel), Go(S::kHold), Stay(S::kIdle, "already idle"), No(kNoBabbling),
     No(kNoTraining), No(kNoTraining), No(kNoReach)},
    // kBabbling
    {No("already babbling"), No(kBabblingBusy), No(kBabblingBusy), No(kBabblingBusy), Go(S::kHold),
     Go(S::kIdle), Go(S::kHold), No(kNoTraining), No(kNoTraining), No(kNoReach)},
    // kTraining
    {No(kTrainingBusy), No("already training"), No(kTrainingBusy), No(kTrainingBusy), Go(S::kHold),
     Go(S::kIdle), No(kNoBabbling), Go(S::kReady), Go(S::kHold), No(kNoReach)},
    // kReady
    {Go(S::kBabbling), Go(S::kTraining, Guard::kDataset), Go(S::kTracking),
     Go(S::kReaching, Guard::kModel), Go(S::kHold), Go(S::kIdle), No(kNoBabbling), No(kNoTraining),
     No(kNoTraining), No(kNoReach)},
    // kTracking
    {No(kTrackingBusy), No(kTrackingBusy), No("already tracking"), Go(S::kReaching, Guard::kModel),
     Go(S::kHold), Go(S::kIdle), No(kNoBabbling), No(kNoTraining), No(kNoTraining), No(kNoReach)},
    // kReaching
    {No(kReachingBusy), No(kReachingBusy), Go(S::kTracking), No("already reaching"), Go(S::kHold),
     Go(S::kIdle), No(kNoBabbling), No(kNoTraining), No(kNoTraining), Go(S::kHold)},
    // kHold
    {Go(S::kBabbling), Go(S::kTraining, Guard::kDataset), Go(S::kTracking),
     Go(S::kReaching, Guard::kModel), Stay(S::kHold, "already holding"), Go(S::kIdle),
     No(kNoBabbling), No(kNoTraining), No(kNoTraining), No(kNoReach)},
    // kFault: only a command leaves it.
    {No(kInFault), No(kInFault), No(kInFault), No(kInFault), Go(S::kHold), Go(S::kIdle),
     No(kInFault), No(kInFault), No(kInFault), No(kInFault)},
}};

constexpr std::array<const char*, kNumSupervisorStates> kStateNames{
    "IDLE", "BABBLING", "TRAINING", "READY", "TRACKING", "REACHING", "HOLD", "FAULT"};
constexpr std::array<const char*, kNumTriggers> kTriggerNames{
    "babble",        "train",         "track",           "reach",      "hold", "idle",
    "babbling done", "training done", "training failed", "reach done", "fault"};

bool IsCommand(Trigger trigger) {
  return trigger <= Trigger::kIdle;
}

// rt::EventLog keeps formats by pointer and takes only numbers: the names are baked into one
// format per (state, trigger) and per (state, fault cause), built once before main and kept
// for the life of the process.
struct EventFormats {
  std::array<std::array<std::string, kNumTriggers>, kNumSupervisorStates> transition;
  std::array<std::array<std::string, control::kNumFaultCauses>, kNumSupervisorStates> fault;
  std::array<std::array<std::string, kNumTriggers>, kNumSupervisorStates> refusal;

  EventFormats() {
    for (int s = 0; s < kNumSupervisorStates; ++s) {
      const std::string from = kStateNames[static_cast<std::size_t>(s)];
      for (int t = 0; t < kNumRequestTriggers; ++t) {
        const auto trigger = static_cast<Trigger>(t);
        const std::string name = kTriggerNames[static_cast<std::size_t>(t)];
        const std::string why = IsCommand(trigger) ? "command '" + name + "'" : name;
        const Rule& rule = kTable[static_cast<std::size_t>(s)][static_cast<std::size_t>(t)];
        transition[static_cast<std::size_t>(s)][static_cast<std::size_t>(t)] =
            "supervisor: " + from + " -> " + kStateNames[static_cast<std::size_t>(rule.to)] + " (" +
            why + ") at cycle {}";
        refusal[static_cast<std::size_t>(s)][static_cast<std::size_t>(t)] =
            "supervisor: " + why + " refused in " + from + " at cycle {}";
      }
      for (int c = 0; c < control::kNumFaultCauses; ++c) {
        fault[static_cast<std::size_t>(s)][static_cast<std::size_t>(c)] =
            "supervisor: " + from + " -> FAULT (" +
            control::ToString(static_cast<control::FaultCause>(c)) + ") at cycle {}";
      }
    }
  }
};
const EventFormats kEventFormats;

}  // namespace

const char* ToString(SupervisorState state) {
  const auto i = static_cast<std::size_t>(state);
  return i < kStateNames.size() ? kStateNames[i] : "?";
}

const char* ToString(Trigger trigger) {
  const auto i = static_cast<std::size_t>(trigger);
  return i < kTriggerNames.size() ? kTriggerNames[i] : "?";
}

Decision Supervisor::Evaluate(Trigger trigger) const {
  if (trigger == Trigger::kFault) return {false, state_, "a fault is not a request"};
  const Rule& rule = kTable[static_cast<std::size_t>(state_)][static_cast<std::size_t>(trigger)];
  if (!rule.accepted) return {false, state_, rule.reason};
  if (rule.guard == Guard::kDataset && !has_dataset_) {
    return {false, state_, "no babbling dataset: babble first"};
  }
  if (rule.guard == Guard::kModel && !has_model_) {
    return {false, state_, "no trained model: train first"};
  }
  return {true, rule.to, rule.reason};
}

Decision Supervisor::Request(Trigger trigger, std::uint64_t cycle) {
  const Decision decision = Evaluate(trigger);
  if (!decision.accepted) {
    if (events_ != nullptr && trigger != Trigger::kFault) {
      events_->Post(
          log::Level::kInfo,
          kEventFormats.refusal[static_cast<std::size_t>(state_)][static_cast<std::size_t>(trigger)]
              .c_str(),
          cycle);
    }
    return decision;
  }
  if (trigger == Trigger::kBabblingDone) has_dataset_ = true;
  if (trigger == Trigger::kTrainingDone) has_model_ = true;
  if (decision.state != state_) {
    Move(decision.state, trigger, control::FaultCause::kNone, cycle);
  }
  return decision;
}

void Supervisor::OnFault(control::FaultCause cause, std::uint64_t cycle) {
  if (state_ == SupervisorState::kFault) return;
  Move(SupervisorState::kFault, Trigger::kFault, cause, cycle);
}

void Supervisor::Move(SupervisorState to, Trigger trigger, control::FaultCause cause,
                      std::uint64_t cycle) {
  const SupervisorState from = state_;
  history_[num_transitions_ % kTransitionHistory] = {from, to, trigger, cause, cycle};
  ++num_transitions_;
  state_ = to;
  if (events_ == nullptr) return;
  const auto s = static_cast<std::size_t>(from);
  if (trigger == Trigger::kFault) {
    events_->Post(log::Level::kError,
                  kEventFormats.fault[s][static_cast<std::size_t>(cause)].c_str(), cycle);
  } else {
    events_->Post(log::Level::kInfo,
                  kEventFormats.transition[s][static_cast<std::size_t>(trigger)].c_str(), cycle);
  }
}

std::size_t Supervisor::RecentTransitions(std::span<Transition> out) const {
  const std::size_t kept =
      static_cast<std::size_t>(std::min<std::uint64_t>(num_transitions_, kTransitionHistory));
  const std::size_t n = std::min(kept, out.size());
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = history_[(num_transitions_ - 1 - i) % kTransitionHistory];
  }
  return n;
}

}  // namespace cubreach::daemon
