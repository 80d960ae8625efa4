#pragma once

/// @file
/// The daemon's supervisor state machine (issue 8): which activity the daemon runs (babbling,
/// training, tracking, reaching) or which posture it keeps (idle, hold), which requests it
/// accepts in each state and why it refuses the others, and FAULT, which the fault monitor
/// forces from any state and which only a command (hold or idle) leaves. Every transition is
/// kept (the last kTransitionHistory, for `status`) and posted to an rt::EventLog, so that
/// the real-time cycle can drive the machine and the log is written by another thread.
///
/// The activities themselves are not started here: their owners watch state() and report
/// their end with the completion triggers.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "control/safety/fault_monitor.h"
#include "rt/event_log.h"

namespace cubreach::daemon {

enum class SupervisorState : std::uint8_t {
  kIdle,      ///< the arm idle (no torque); nothing runs
  kBabbling,  ///< the arm babbles through safe poses, collecting the dataset
  kTraining,  ///< the forward model trains in the background; the arm keeps its posture
  kReady,     ///< a model was just trained; the arm held
  kTracking,  ///< the head tracks the ball
  kReaching,  ///< the arm reaches (vision matters: a stale frame faults)
  kHold,      ///< the arm held where it is
  kFault,     ///< the arm in its safe state until a command acknowledges the fault
};
inline constexpr int kNumSupervisorStates = 8;
/// "IDLE", "BABBLING", …
const char* ToString(SupervisorState state);

/// What asks for a change of state.
enum class Trigger : std::uint8_t {
  // Requests, from ctl commands.
  kBabble,
  kTrain,
  kTrack,
  kReach,
  kHold,
  kIdle,
  // Activities reporting their end.
  kBabblingDone,
  kTrainingDone,
  kTrainingFailed,
  kReachDone,
  // The fault monitor (only through OnFault).
  kFault,
};
inline constexpr int kNumTriggers = 11;
/// "babble", …, "babbling done", …, "fault".
const char* ToString(Trigger trigger);

/// One change of state and what caused it. Trivially copyable.
struct Transition {
  SupervisorState from{SupervisorState::kIdle};
  SupervisorState to{SupervisorState::kIdle};
  Trigger trigger{Trigger::kIdle};
  control::FaultCause fault_cause{control::FaultCause::kNone};  ///< for Trigger::kFault
  std::uint64_t cycle{0};
};

/// The answer to a request.
struct Decision {
  bool accepted{false};
  SupervisorState state{SupervisorState::kIdle};  ///< the state after the request
  /// Why it was refused, or a note on an accepted request that changed nothing ("already
  /// holding"); "" otherwise. Always a string literal.
  const char* reason{""};
};

inline constexpr std::size_t kTransitionHistory = 16;

/// Copyable value type. Every method is real-time safe (no allocation, lock, exception or
/// formatting) and is called from one thread, the control loop's.
class Supervisor {
 public:
  /// `events` (may be null) receives one event per transition and per refusal; it must
  /// outlive the supervisor's use.
  explicit Supervisor(rt::EventLog* events = nullptr) : events_(events) {}

  /// Decides `trigger` (anything but kFault) at cycle `cycle`, and makes the transition when
  /// accepted.
  Decision Request(Trigger trigger, std::uint64_t cycle);

  /// What Request would decide now, without acting (for `status` and tests).
  Decision Evaluate(Trigger trigger) const;

  /// Forces FAULT from any state (nothing happens when already in FAULT).
  void OnFault(control::FaultCause cause, std::uint64_t cycle);

  SupervisorState state() const { return state_; }

  /// Training needs a dataset, tracking and reaching a model. A completed babbling or
  /// training sets them; the daemon sets them at start-up from what is on disk.
  bool has_dataset() const { return has_dataset_; }
  bool has_model() const { return has_model_; }
  void SetDatasetAvailable(bool available) { has_dataset_ = available; }
  void SetModelAvailable(bool available) { has_model_ = available; }

  /// Transitions made since construction.
  std::uint64_t num_transitions() const { return num_transitions_; }
  /// Copies the most recent transitions, newest first, into `out`; returns how many
  /// (at most kTransitionHistory).
  std::size_t RecentTransitions(std::span<Transition> out) const;

 private:
  void Move(SupervisorState to, Trigger trigger, control::FaultCause cause, std::uint64_t cycle);

  rt::EventLog* events_;
  SupervisorState state_{SupervisorState::kIdle};
  bool has_dataset_{false};
  bool has_model_{false};
  std::array<Transition, kTransitionHistory> history_{};
  std::uint64_t num_transitions_{0};
};

}  // namespace cubreach::daemon
