#include "control/safety/workspace_guard.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;
using kin::ArmPart;

constexpr double kRad = std::numbers::pi / 180.0;

// Keeps the tighter (smaller margin) of `best` and a new distance.
void Consider(double distance, double clearance, GuardObstacle obstacle, ArmPart part,
              Clearance* best) {
  const double margin = distance - clearance;
  if (margin < best->margin_m) {
    best->margin_m = margin;
    best->distance_m = distance;
    best->obstacle = obstacle;
    best->part = part;
  }
}

}  // namespace

const char* ToString(GuardObstacle obstacle) {
  switch (obstacle) {
    case GuardObstacle::kNone:
      return "nothing";
    case GuardObstacle::kTable:
      return "the table";
    case GuardObstacle::kChest:
      return "the chest";
    case GuardObstacle::kHead:
      return "the head";
  }
  return "?";
}

std::string Describe(const Clearance& c) {
  if (c.obstacle == GuardObstacle::kNone) {
    return c.safe ? "nothing near" : "a posture that is not 7 finite angles";
  }
  return fmt::format("the {} {:.0f} mm from {} (clearance {:.0f} mm)", kin::ToString(c.part),
                     c.distance_m * 1e3, ToString(c.obstacle), (c.distance_m - c.margin_m) * 1e3);
}

void WorkspaceGuard::Configure(const kin::IcubKinematics& kinematics, kin::Side side,
                               const kin::TorsoAngles& torso, const kin::HeadAngles& head,
                               const WorkspaceGuardConfig& config) {
  auto check = [](bool ok, const char* key, const char* what) {
    if (!ok) throw std::invalid_argument(fmt::format("workspace_guard.{}: {}", key, what));
  };
  check(config.table_clearance_m >= 0.0 && std::isfinite(config.table_clearance_m),
        "table_clearance_m", "must be ≥ 0");
  check(config.body_clearance_m >= 0.0 && std::isfinite(config.body_clearance_m),
        "body_clearance_m", "must be ≥ 0");
  check(config.path_step_deg > 0.0 && std::isfinite(config.path_step_deg), "path_step_deg",
        "must be > 0");
  check(config.table_top_size_m[0] > 0.0 && config.table_top_size_m[1] > 0.0, "table_top_size_m",
        "must be > 0 along x and y");
  check(config.table_top_centre_m[2] > 0.0, "table_top_centre_m",
        "the top must be above the floor");
  config_ = config;
  kinematics_ = kinematics;
  side_ = side;
  torso_ = torso;
  // The table's top and everything under it down to the floor, in the root frame (whose axes
  // are the world's, turned half a turn about z: the box stays axis-aligned).
  const Eigen::Vector3d top(config.table_top_centre_m[0], config.table_top_centre_m[1],
                            config.table_top_centre_m[2]);
  const Eigen::Vector3d half(0.5 * config.table_top_size_m[0], 0.5 * config.table_top_size_m[1],
                             0.5 * top.z());
  table_.X_RootBox = kinematics_.X_RootWorld() * Eigen::Translation3d(top.x(), top.y(), half.z());
  table_.half_extents = half;
  chest_ = kin::ChestVolume(kinematics_, torso_);
  head_ = kin::HeadVolume(kinematics_, torso_, head);
  configured_ = true;
}

void WorkspaceGuard::SetHead(std::span<const double> head) noexcept {
  if (!configured_ || head.size() != static_cast<std::size_t>(kin::kHeadJoints)) return;
  if (!std::all_of(head.begin(), head.end(), [](double v) { return std::isfinite(v); })) return;
  head_ = kin::HeadVolume(kinematics_, torso_, head.first<kin::kHeadJoints>());
}

Clearance WorkspaceGuard::Check(std::span<const double> arm) const noexcept {
  Clearance c;
  if (!enabled()) return c;
  if (arm.size() != static_cast<std::size_t>(kin::kArmJoints) ||
      !std::all_of(arm.begin(), arm.end(), [](double v) { return std::isfinite(v); })) {
    c.safe = false;
    c.margin_m = -std::numeric_limits<double>::infinity();
    return c;
  }
  const auto parts = kin::ArmVolume(kinematics_, side_, torso_, arm.first<kin::kArmJoints>());
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const kin::Capsule& capsule = parts[p];
    const ArmPart part = kin::kArmCapsuleParts[p];
    if (config_.table) {
      Consider(kin::Distance(capsule, table_), config_.table_clearance_m, GuardObstacle::kTable,
               part, &c);
    }
    // The upper arm is joined to the chest at the shoulder: only the forearm and hand can
    // come back to the body.
    if (part == ArmPart::kUpperArm) continue;
    Consider(kin::Distance(capsule, chest_), config_.body_clearance_m, GuardObstacle::kChest, part,
             &c);
    Consider(kin::Distance(capsule, head_), config_.body_clearance_m, GuardObstacle::kHead, part,
             &c);
  }
  c.safe = c.margin_m >= 0.0;
  return c;
}

Clearance WorkspaceGuard::CheckPath(std::span<const double> from,
                                    std::span<const double> to) const noexcept {
  if (!enabled()) return {};
  constexpr auto kN = static_cast<std::size_t>(kin::kArmJoints);
  if (from.size() != kN || to.size() != kN) return Check({});
  double longest = 0.0;
  for (std::size_t j = 0; j < kN; ++j) longest = std::max(longest, std::fabs(to[j] - from[j]));
  if (!std::isfinite(longest)) return Check({});
  const int steps =
      std::max(1, static_cast<int>(std::ceil(longest / (config_.path_step_deg * kRad))));
  // An arm found too close may move away: until it is clear, each posture must be no closer
  // than the one before it; once clear it must stay clear, and the end must be clear.
  Clearance previous = Check(from);
  Clearance tightest = previous.safe ? previous : Clearance{};
  std::array<double, kN> q{};
  for (int s = 1; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    for (std::size_t j = 0; j < kN; ++j) q[j] = from[j] + t * (to[j] - from[j]);
    const Clearance c = Check(q);
    if (!c.safe && (previous.safe || c.margin_m < previous.margin_m || s == steps)) return c;
    if (c.safe && c.margin_m < tightest.margin_m) tightest = c;
    previous = c;
  }
  return tightest;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::WorkspaceGuardConfig>::Describe(Fields<control::WorkspaceGuardConfig>* f) {
  using C = control::WorkspaceGuardConfig;
  f->Add("enabled", &C::enabled,
         "Check the arm's set-points and babbling's poses against the table and the body");
  f->Add("table", &C::table, "There is a table in front of the robot");
  f->Add("table_top_centre_m", &C::table_top_centre_m,
         "Centre of the table's top surface (world frame) [m]");
  f->Add("table_top_size_m", &C::table_top_size_m, "The top's size along world x and y [m]");
  f->Add("table_clearance_m", &C::table_clearance_m,
         "The arm's covers keep this far from the table [m]", Range{0.0, 0.5});
  f->Add("body_clearance_m", &C::body_clearance_m,
         "The forearm and hand keep this far from the chest and head [m]", Range{0.0, 0.5});
  f->Add("path_step_deg", &C::path_step_deg,
         "A babbling move is checked at postures this far apart [deg]", Range{0.1, 30.0});
}
}  // namespace cubreach::config
