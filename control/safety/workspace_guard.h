#pragma once

/// @file
/// The arm's set-points checked against the table and the robot's own body before they leave
/// the controller (issue 18: "poses are checked before they are commanded against a
/// conservative model of the table plane and the body"). The arm is three capsules and the body
/// two boxes from kinematics/body_volume.h; the table is the box under its top, down to the
/// floor. This guards motion only: what the controller predicts stays the learnt model's.
///
/// Where it acts: the arm's GroupOutput (group_output.h) checks every cycle's limited
/// set-points and holds the last ones when the new ones would come closer than the clearance
/// and closer than the last ones did (so an arm that starts too close may still move away);
/// babbling checks each pose and the straight joint-space path to it before it moves, and
/// skips the pose when any point of the path is too close.

#include <cstdint>
#include <limits>
#include <span>
#include <string>

#include "core/config_schema.h"
#include "kinematics/body_volume.h"
#include "kinematics/frames.h"

namespace cubreach::control {

struct WorkspaceGuardConfig {
  bool enabled{true};
  /// The table: the box under its top surface down to the floor (world frame [m]); off when
  /// there is no table in front of the robot.
  bool table{true};
  std::array<double, 3> table_top_centre_m{0.45, 0.0, 0.55};
  std::array<double, 2> table_top_size_m{0.6, 1.0};  ///< along the world's x and y
  /// The arm keeps this far from the table and from the chest and head [m].
  double table_clearance_m{0.01};
  double body_clearance_m{0.02};
  /// A path is checked at postures this far apart in joint space (the largest joint's step)
  /// [deg].
  double path_step_deg{3.0};
};

enum class GuardObstacle : std::uint8_t { kNone, kTable, kChest, kHead };
const char* ToString(GuardObstacle obstacle);

/// The arm's nearest approach to what it must not touch, relative to the clearance.
struct Clearance {
  bool safe{true};
  GuardObstacle obstacle{GuardObstacle::kNone};  ///< the tightest one
  kinematics::ArmPart part{kinematics::ArmPart::kHand};
  double distance_m{std::numeric_limits<double>::infinity()};  ///< surface to surface
  double margin_m{std::numeric_limits<double>::infinity()};    ///< distance − clearance
};
/// "the hand 4 mm from the table (clearance 15 mm)".
std::string Describe(const Clearance& clearance);

/// Copyable. Configure before the loop; the rest is real-time safe and const but SetHead.
class WorkspaceGuard {
 public:
  /// Throws std::invalid_argument naming the key for a negative clearance, a path step that
  /// is not positive, or a table of no size.
  void Configure(const kinematics::IcubKinematics& kinematics, kinematics::Side side,
                 const kinematics::TorsoAngles& torso, const kinematics::HeadAngles& head,
                 const WorkspaceGuardConfig& config);
  bool enabled() const { return configured_ && config_.enabled; }
  const WorkspaceGuardConfig& config() const { return config_; }

  /// The head's posture (board order [rad]): the head's box moves with the neck.
  void SetHead(std::span<const double> head) noexcept;

  /// The arm at `arm` (7 board angles [rad]). Not finite or not 7: unsafe. Always safe while
  /// disabled.
  Clearance Check(std::span<const double> arm) const noexcept;
  /// Every posture of the straight joint-space line from `from` to `to` (7 each), at
  /// path_step_deg: the first unsafe one's clearance, else the tightest. From a posture that is
  /// already too close, the path may go on while it gets no closer (the way out); `to` must be
  /// clear.
  Clearance CheckPath(std::span<const double> from, std::span<const double> to) const noexcept;

 private:
  WorkspaceGuardConfig config_{};
  bool configured_{false};
  kinematics::IcubKinematics kinematics_{};
  kinematics::Side side_{kinematics::Side::kRight};
  kinematics::TorsoAngles torso_{};
  kinematics::OrientedBox table_{};
  kinematics::OrientedBox chest_{};
  kinematics::OrientedBox head_{};
};

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::WorkspaceGuardConfig> {
  static void Describe(Fields<control::WorkspaceGuardConfig>* f);
};
}  // namespace cubreach::config
