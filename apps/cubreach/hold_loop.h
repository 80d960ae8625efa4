#pragma once

/// @file
/// The robot held by a command-line verb as cubreachd's loop holds it (bringup check, calibrate
/// record-head): every group that takes position commands enabled and held in position mode,
/// and every cycle its set-points written, the robot stepped, a period slept, every group read.
/// A verb moves one joint at a time by changing its target, and does slower work (grabbing
/// pairs, asking the operator) on another thread while the loop goes on: the boards must keep
/// hearing from the robot PC, and reads paused longer than a board's silence bound would read
/// as a silent board.

#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <string>
#include <vector>

#include <pthread.h>
#include <sched.h>

#include "control/safety/setpoint_limiter.h"
#include "hal/robot.h"

namespace cubreach::cli {

/// This thread at SCHED_FIFO `priority`, as cubreachd's loop (0: left as it is); a refusal is
/// a warning on stderr naming `who` ("the check").
void SetLoopPriority(int priority, const char* who);

/// Reads every group, as a loop's cycles would, until none reports a fault or `limit` passes:
/// the broadcasts queued since Configure are read oldest first, and a pause of this process
/// longer than a board's silence bound reads as a silent board until the queue is drained.
void ReadUntilFresh(hal::Robot& robot, double period_s, std::chrono::milliseconds limit);

/// The set-point limiter's velocity cap [rad/s] for a joint whose own limit is `joint_max`
/// [rad/s]: its velocity_fraction of it, at most max_velocity_deg_s.
double VelocityCap(const control::SetpointLimiterConfig& limits, double joint_max);

/// A fault that clears at the next reads (this process held up past a board's silence bound)
/// is counted; one that lasts 50 ms is real.
class FaultGrace {
 public:
  /// This cycle's first fault ("" for none); true once one has lasted 50 ms.
  bool Lasting(const std::string& fault);
  /// "; N passing faults (this process held up)", or "" for none.
  std::string Note() const;

 private:
  bool faulted_{false};
  std::chrono::steady_clock::time_point since_{};
  int passing_{0};
};

class HoldLoop {
 public:
  /// Called with the step's name and the fault when a fault has lasted 50 ms; must not return
  /// (it throws: the verb fails).
  using OnFault = std::function<void(const std::string& step, const std::string& fault)>;

  HoldLoop(hal::Robot& robot, double period_s, OnFault on_fault);

  /// Enables every group that takes position commands (a busy bus retried for 2 s) and holds it
  /// at its measured posture. "" when done, else why not (nothing more is held).
  std::string HoldEveryGroup();

  std::size_t size() const { return groups_.size(); }
  hal::JointGroup& group(std::size_t g) const { return *groups_[g]; }
  /// The held group called `name`, or none.
  const hal::JointGroup* find(const std::string& name, std::size_t* index) const;
  /// What group `g` is held at.
  hal::JointState& target(std::size_t g) { return targets_[g]; }
  const hal::JointState& target(std::size_t g) const { return targets_[g]; }
  /// Every group's target, in group order.
  const std::vector<hal::JointState>& targets() const { return targets_; }
  /// Group `g` as read in the last cycle.
  const hal::JointState& reading(std::size_t g) const { return readings_[g]; }
  const FaultGrace& grace() const { return grace_; }

  /// One cycle; the first joint fault read ("" for none).
  std::string Cycle();
  /// Cycle(), and OnFault(step, ...) once a fault has lasted 50 ms.
  void CycleOrFail(const std::string& step);
  /// Cycles for `duration`, as CycleOrFail.
  void CycleFor(std::chrono::duration<double> duration, const std::string& step);
  /// Moves group `g` to `goal` [rad, every joint] along a straight line in joint space, the
  /// joint that goes furthest at `speed` [rad/s] (the target ramped every cycle), then holds it
  /// there for `dwell`.
  void Ramp(std::size_t g, const std::vector<double>& goal, double speed,
            std::chrono::duration<double> dwell, const std::string& step);

  /// Runs `work` on another thread at normal priority while cycling, and returns its result. A
  /// lasting fault meanwhile sets abandoned() and waits for `work` to end before OnFault.
  template <class Work>
  auto CycleWhile(Work&& work, const std::string& step) {
    // A thread inherits the loop's SCHED_FIFO, and on one CPU a busy one of the same priority
    // would keep the loop from running.
    auto done = std::async(std::launch::async, [&work] {
      sched_param normal{};
      (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
      return work();
    });
    try {
      while (done.wait_for(std::chrono::seconds(0)) != std::future_status::ready) {
        CycleOrFail(step);
      }
    } catch (...) {
      abandoned_ = true;
      done.wait();
      throw;
    }
    return done.get();
  }
  const std::atomic<bool>& abandoned() const { return abandoned_; }

 private:
  hal::Robot& robot_;
  double period_s_;
  OnFault on_fault_;
  std::vector<hal::JointGroup*> groups_;
  std::vector<hal::JointState> targets_, readings_;
  FaultGrace grace_;
  std::atomic<bool> abandoned_{false};
};

}  // namespace cubreach::cli
