#pragma once

/// @file
/// The simulator runner: owns the World, its renderer and (when asked) the threads that step
/// and render it, and passes commands, states and frames across threads without blocking the
/// clients. Two ways to run:
///   - lock-step: the client advances simulated time itself (Advance, called by
///     hal::Robot::Step); as fast as possible, deterministic — tests and the demo;
///   - paced: a stepping thread keeps simulated time in step with the wall clock (times a
///     factor), so that independent clients — the controller, or the virtual CAN boards of
///     `cubreach sim --can` — see a world that moves on its own, like the real robot.
/// Either way, each joint group has a lock-free mailbox for commands (client → world) and one
/// for states (world → client), and frames are rendered from a snapshot of the poses taken at
/// the frame's simulated time, so rendering never touches the physics.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "hal/stereo_camera.h"
#include "hal/types.h"
#include "rt/triple_buffer.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace cubreach::sim {

struct SimulationOptions {
  /// Step on a thread of its own, paced to the wall clock (else the client steps: lock-step).
  bool paced{false};
  double real_time_factor{1.0};  ///< when paced: simulated seconds per wall-clock second
  bool render{true};             ///< produce stereo frames at the scenario's rate
  /// Render on a thread of its own (always so when paced). In lock-step, frames are otherwise
  /// rendered inside Advance, so every frame is delivered while its step runs and runs are
  /// bit-identical; with the thread, every frame is still rendered (the physics waits when it
  /// gets a frame ahead), each image is that of its instant, but it reaches the client a little
  /// later, depending on the thread timing. When paced, a frame the renderer has not begun when
  /// the next falls due is skipped, as a camera would drop it.
  bool render_thread{false};
};

/// Three pictures of one instant, for reports.
struct Snapshot {
  std::int64_t time_ns{0};
  cv::Mat world;  ///< the world-view camera
  cv::Mat left;
  cv::Mat right;
  GroundTruth truth;
};

/// Not copyable. Thread safety: Advance, Start and Stop from one controlling thread; each
/// group's WriteCommand from one thread at a time and ReadState from one thread at a time
/// (real-time safe: no lock, no allocation); WaitFrame from any thread.
class Simulation {
 public:
  /// Builds the world and, when rendering, the renderer (std::runtime_error if EGL fails).
  Simulation(const Scenario& scenario, const SimulationOptions& options = {});
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  const SimulationOptions& options() const { return options_; }
  const Scenario& scenario() const { return world_.scenario(); }
  const SceneDescription& scene() const { return world_.scene(); }
  const kinematics::IcubKinematics& kinematics() const { return world_.kinematics(); }

  // ----- time -----
  /// Lock-step: advances simulated time by `period_ns` in whole physics steps (a remainder is
  /// carried to the next call), producing the frames that fall due. Returns false once the
  /// physics has failed. Does nothing in paced mode (returns healthy()).
  bool Advance(std::int64_t period_ns);
  /// Paced: starts / stops the stepping and rendering threads (no-ops in lock-step).
  void Start();
  void Stop();
  bool running() const { return running_.load(); }
  /// Simulated time now [ns]. Real-time safe, any thread.
  std::int64_t now_ns() const { return now_ns_.load(std::memory_order_acquire); }
  bool healthy() const { return !failed_.load(std::memory_order_acquire); }
  /// Why the simulation stopped (empty while it runs).
  std::string failure() const;
  /// Paced: how far simulated time has fallen behind the wall clock at worst [ns].
  std::int64_t max_lag_ns() const { return max_lag_ns_.load(); }

  // ----- joint groups -----
  std::size_t num_groups() const { return world_.num_groups(); }
  const GroupInfo& group_info(std::size_t group) const { return world_.group_info(group); }
  int FindGroup(std::string_view name) const { return world_.FindGroup(name); }
  /// What the world holds for a group at the start (idle, default reference speeds): where a
  /// client's own copy of the command starts.
  const GroupCommand& initial_command(std::size_t group) const {
    return initial_commands_.at(group);
  }
  /// Publishes a group's latest requests (taken at the next physics step).
  void WriteCommand(std::size_t group, const GroupCommand& command);
  /// The group's latest state.
  void ReadState(std::size_t group, GroupState* state);

  // ----- frames and truth -----
  /// Waits up to `timeout_ns` for a stereo pair newer than `after_sequence` and copies it (into
  /// the buffers of `frame`), with its ground truth when `truth` is given. kTimeout when none
  /// came (in lock-step, frames only come as Advance runs); kFault once the physics failed or
  /// when rendering is off.
  hal::Status WaitFrame(std::uint64_t after_sequence, std::int64_t timeout_ns,
                        hal::StereoFrame* frame, GroundTruth* truth = nullptr);
  /// Called with every new pair on the thread that produced it (e.g. to publish frames to
  /// shared memory). Set before Start.
  void SetFrameCallback(std::function<void(const hal::StereoFrame&, const GroundTruth&)> callback);
  /// Ground truth now (lock-step), or at the last instant the stepping thread published
  /// (paced: every 10 ms of simulated time).
  GroundTruth Truth();
  /// The world camera and both eyes now (lock-step) or at the last published instant (paced).
  Snapshot TakeSnapshot();

  // ----- the operator's hands -----
  /// Where an operator puts the ball out of the way (on the floor a metre behind the robot)
  /// and back (the scenario's place).
  static Eigen::Vector3d BallAside(const Scenario& scenario);
  static Eigen::Vector3d BallHome(const Scenario& scenario);
  enum class BallMove {
    kMoved,
    kRefused,  ///< the place overlaps something (the arm?): the ball stays where it was
    kPending,  ///< no physics step took it within the timeout (or a later move replaced it)
  };
  /// Moves the ball (at rest) at the next physics step, from any thread, as an operator's
  /// hands move it on the robot (e.g. away while the arm babbles), and waits up to `timeout`
  /// for that step. In lock-step the steps are the caller's Advance: from that same thread,
  /// a zero timeout (kPending), then Advance.
  BallMove MoveBall(const Eigen::Vector3d& p_World, std::chrono::nanoseconds timeout);
  /// Ball moves done and refused so far.
  std::uint64_t ball_moves() const { return ball_moves_.load(); }
  std::uint64_t ball_moves_refused() const { return ball_moves_refused_.load(); }

  /// The world itself, for lock-step tests and tools (throws std::logic_error when paced and
  /// running: the stepping thread owns it then).
  World& world();

 private:
  struct Pending {
    ScenePose pose;
    GroundTruth truth;
    std::uint64_t index{0};
    bool ready{false};
  };

  bool StepOnce();
  void ProduceFrame();
  void Deliver(const ScenePose& pose, const GroundTruth& truth, std::uint64_t index);
  void AddNoise(cv::Mat* image, std::uint64_t frame_index, int eye) const;
  void SteppingThread();
  void RenderingThread();
  void PublishStates();
  void PublishTruth();
  Renderer& renderer();

  World world_;
  SimulationOptions options_;
  std::unique_ptr<Renderer> renderer_;
  std::vector<GroupCommand> initial_commands_;
  std::vector<std::unique_ptr<rt::TripleBuffer<GroupCommand>>> commands_;
  std::vector<std::unique_ptr<rt::TripleBuffer<GroupState>>> states_;

  std::atomic<std::int64_t> now_ns_{0};
  std::atomic<bool> failed_{false};
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> max_lag_ns_{0};
  std::atomic<bool> ball_move_pending_{false};
  std::atomic<std::uint64_t> ball_move_taken_{0};  // 2 × the last move taken + (1: moved)
  std::atomic<std::uint64_t> ball_moves_{0};
  std::atomic<std::uint64_t> ball_moves_refused_{0};
  std::int64_t carry_ns_{0};
  std::int64_t frame_period_ns_{0};
  std::uint64_t next_frame_{0};
  std::vector<std::int16_t> noise_;

  ScenePose pose_;  // scratch of the stepping side
  GroundTruth truth_;

  std::mutex render_mutex_;             // one renderer user at a time
  cv::Mat render_left_, render_right_;  // the producing side's images

  mutable std::mutex mutex_;  // guards everything below
  std::string failure_text_;
  std::condition_variable frame_ready_;
  std::condition_variable render_wanted_;
  std::condition_variable render_taken_;  // lock-step: the rendering thread took a frame
  hal::StereoFrame latest_;
  GroundTruth latest_truth_;
  Pending pending_;
  ScenePose published_pose_;
  GroundTruth published_truth_;
  std::function<void(const hal::StereoFrame&, const GroundTruth&)> callback_;
  Eigen::Vector3d ball_move_to_{Eigen::Vector3d::Zero()};
  std::uint64_t ball_move_requests_{0};

  std::thread stepper_;
  std::thread render_thread_;
};

/// "moved", or why not ("refused: …", "not taken: …").
const char* ToString(Simulation::BallMove move);

}  // namespace cubreach::sim
