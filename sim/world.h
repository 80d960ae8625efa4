#pragma once

/// @file
/// The ODE world: the robot built from the DH tables, its motor boards, the floor, the table,
/// the ball and extra objects, stepped at a fixed step. Single-threaded and knows nothing of
/// the HAL's threads, of CAN or of rendering: commands come in as GroupCommand values, states
/// go out as GroupState values, and the scene goes out as ScenePose/GroundTruth values
/// (sim::Simulation does the threading).
///
/// Determinism: one thread, ODE's exact (dWorldStep) solver, a simple collision space whose
/// pair order is fixed by creation order, no wall-clock input. The same scenario and the same
/// commands at the same steps give bit-identical states.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hal/types.h"
#include "kinematics/frames.h"
#include "sim/motor.h"
#include "sim/robot_model.h"
#include "sim/scenario.h"
#include "sim/scene.h"

namespace cubreach::sim {

/// Most joints a group has (the arm has 7).
inline constexpr std::size_t kMaxGroupJoints = 8;
using JointArray = std::array<double, kMaxGroupJoints>;

/// Everything a client has asked of a joint group: values, not events. Each kind of request
/// carries a serial number that changes when the client writes it again, so that the world
/// can tell a new request from the one it has applied. Fixed size, copyable without allocation.
struct GroupCommand {
  bool enabled{false};
  hal::ControlMode mode{hal::ControlMode::kIdle};
  std::uint64_t mode_serial{0};  ///< bumped by Enable, Disable and SetControlMode
  JointArray position{};
  std::uint64_t position_serial{0};
  JointArray velocity{};
  std::uint64_t velocity_serial{0};
  JointArray reference_velocity{};
  std::uint64_t reference_serial{0};
};

/// What the world measured for a group after a step.
struct GroupState {
  JointArray position{};  ///< [rad], board order
  JointArray velocity{};  ///< [rad/s]
  std::array<hal::FaultMask, kMaxGroupJoints> faults{};
  std::int64_t stamp_ns{0};
  hal::ControlMode mode{hal::ControlMode::kIdle};
  bool enabled{false};
  bool motion_done{true};  ///< every position-mode trajectory has arrived
};

/// A group's fixed description.
struct GroupInfo {
  std::string name;
  std::vector<std::string> joint_names;
  std::vector<hal::JointLimits> limits;  ///< published limits (the board keeps inside them)
  bool locked{false};                    ///< held by a brake; commands are not accepted
};

/// Physics steps in which the robot touched something, since the world was built: the
/// simulator's truth for what a guard or a planner claims to avoid.
struct ContactCounts {
  std::uint64_t robot_static_steps{0};  ///< the table, the floor
  std::uint64_t robot_ball_steps{0};
  std::uint64_t robot_object_steps{0};
};

/// Not copyable.
class World {
 public:
  /// Builds the world. Throws config::ConfigError for a placement problem (an object inside
  /// the robot, the table or another object), std::invalid_argument for other bad input.
  explicit World(const Scenario& scenario);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const Scenario& scenario() const { return scenario_; }
  const kinematics::IcubKinematics& kinematics() const { return kin_; }
  const RobotModel& model() const { return model_; }
  std::int64_t time_ns() const { return time_ns_; }
  std::int64_t step_ns() const { return step_ns_; }
  std::uint64_t steps() const { return steps_; }

  /// Advances one physics step, running every motor board first. Returns false, without
  /// stepping, once the physics has blown up (see failure()).
  bool Step();
  /// Why the physics stopped; empty while it runs.
  const std::string& failure() const { return failure_; }
  const ContactCounts& contacts() const { return contacts_; }

  // ----- joint groups -----
  std::size_t num_groups() const { return groups_.size(); }
  const GroupInfo& group_info(std::size_t group) const { return groups_.at(group).info; }
  /// Index of the group called `name`, or −1.
  int FindGroup(std::string_view name) const;
  /// The client's latest requests; applied at the next Step. Real-time safe.
  void SetCommand(std::size_t group, const GroupCommand& command);
  /// The requests the world holds for a group (initially: idle, the default reference speeds).
  const GroupCommand& command(std::size_t group) const { return groups_.at(group).command; }
  /// The group's state after the last step. Real-time safe.
  void GetState(std::size_t group, GroupState* state) const;

  // ----- scene -----
  /// The calibration board's frame in the world now (scenario().calibration_board; identity
  /// when it is not enabled).
  Eigen::Isometry3d X_WorldCalibrationBoard() const;
  const SceneDescription& scene() const { return scene_; }
  /// Poses now; `pose` sized by scene().num_bodies (resized if not). Real-time safe once sized.
  void CapturePose(ScenePose* pose) const;
  /// Ground truth now: ball and markers in the world and in both eyes, with occlusion tests.
  void ComputeGroundTruth(GroundTruth* truth) const;
  /// An empty GroundTruth sized for this world.
  GroundTruth MakeGroundTruth() const;

  /// Pose of a hand frame from the physics (bodies as ODE holds them), in the world.
  Eigen::Isometry3d X_WorldHandFromPhysics(kinematics::Side side) const;
  /// Pose of a hand frame from the DH forward kinematics of the encoders, in the world.
  Eigen::Isometry3d X_WorldHandFromEncoders(kinematics::Side side) const;
  /// Pose of an eye's frame (its camera frame) from the physics (the eye body as ODE holds it).
  Eigen::Isometry3d X_WorldEyeFromPhysics(kinematics::Side eye) const;
  /// Eye camera pose from the head kinematics and the encoders.
  Eigen::Isometry3d X_WorldCamera(kinematics::Side eye) const;
  /// Board angles now [rad].
  std::array<double, 3> TorsoAngles() const;
  std::array<double, 7> ArmAngles(kinematics::Side side) const;
  std::array<double, 6> HeadAngles() const;

  /// The ball's centre now (NaN if there is no ball).
  Eigen::Vector3d BallPosition() const;
  /// Moves the ball (at rest) — like iCub_SIM's `world set ball`. Returns false when there is
  /// no ball or the new place overlaps something (then the ball stays where it was).
  bool SetBallPosition(const Eigen::Vector3d& p_World);

  /// For tests of the blow-up detection: sets a dynamic body's velocity (may be NaN).
  void SetBodyVelocityForTest(const std::string& body, const Eigen::Vector3d& v_World);

 private:
  struct Impl;
  struct GroupRuntime {
    GroupInfo info;
    std::vector<MotorBoard> boards;
    /// hinge velocities = to_hinge × board velocities; board positions = to_board × hinges
    /// (both |hinges| × n and n × |hinges|, at most 8 × 8).
    std::vector<int> hinges;
    std::array<std::array<double, kMaxGroupJoints>, kMaxGroupJoints> to_hinge{};
    std::array<std::array<double, kMaxGroupJoints>, kMaxGroupJoints> to_board{};
    std::vector<double> locked_position;  ///< board angles of a locked group
    GroupCommand command{};
    GroupCommand applied{};
    GroupState state{};
  };

  void BuildGroups();
  void ApplyCommands();
  void RunBoards();
  void UpdateStates();
  bool CheckHealth();
  void ReadBoard(const GroupRuntime& g, JointArray* q, JointArray* qd) const;
  double HingeAngle(int hinge) const;
  void RefreshHinges();
  /// Puts the calibration board at the pose its schedule holds at time_ns_, and commands the
  /// head to the schedule's posture.
  void RunCalibrationSchedule();

  Scenario scenario_;
  kinematics::IcubKinematics kin_;
  RobotModel model_;
  SceneDescription scene_;
  std::unique_ptr<Impl> impl_;
  std::vector<GroupRuntime> groups_;
  std::vector<double> hinge_angle_, hinge_rate_;  // read once per step
  int right_arm_group_{-1}, left_arm_group_{-1}, head_group_{-1}, torso_group_{-1};
  std::int64_t step_ns_{1'000'000};
  std::int64_t time_ns_{0};
  std::uint64_t steps_{0};
  std::string failure_;
  ContactCounts contacts_{};
};

}  // namespace cubreach::sim
