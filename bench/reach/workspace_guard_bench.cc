// The workspace guard's cost (control/safety/workspace_guard.h) beside its anchor, the arm's
// forward kinematics to the hand (IcubKinematics::X_RootHand), in the same run: one posture
// check (every cycle, on the arm's set-points), and one babbling path check (once per pose).
// Postures: uniform over the demo's babbling box; ns of this thread's CPU time, medians.

#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "bench/anfis/bench_util.h"
#include "control/safety/workspace_guard.h"
#include "kinematics/frames.h"

int main() {
  using namespace cubreach;
  namespace kin = cubreach::kinematics;
  constexpr double kDeg = std::numbers::pi / 180.0;
  const kin::IcubKinematics kinematics;
  const kin::HeadAngles head{-32 * kDeg, 0.0, -16 * kDeg, -25 * kDeg, 0.0, 11 * kDeg};
  control::WorkspaceGuard guard;
  guard.Configure(kinematics, kin::Side::kRight, {}, head, {});
  const std::array<double, 6> lo{-33, 37, 28, 70, 18, -35}, hi{-13, 57, 53, 90, 45, -5};
  std::mt19937 rng(1);
  std::vector<kin::ArmAngles> postures(1000);
  for (auto& q : postures) {
    for (std::size_t j = 0; j < 6; ++j) {
      q[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng) * kDeg;
    }
    q[6] = 5.0 * kDeg;
  }
  const kin::TorsoAngles torso{};
  double sink = 0.0;
  const long n = static_cast<long>(postures.size());
  const double fk_ns = anfis::bench::NsPerOp(21, n, [&] {
    for (const auto& q : postures)
      sink += kinematics.X_RootHand(kin::Side::kRight, torso, q).translation().z();
  });
  int safe = 0;
  const double check_ns = anfis::bench::NsPerOp(21, n, [&] {
    for (const auto& q : postures) safe += guard.Check(q).safe ? 1 : 0;
  });
  const double path_ns = anfis::bench::NsPerOp(5, n - 1, [&] {
    for (std::size_t i = 1; i < postures.size(); ++i) {
      safe += guard.CheckPath(postures[i - 1], postures[i]).safe ? 1 : 0;
    }
  });
  std::printf("workspace guard, %ld postures of the demo's babbling box (%.0f %% of checks safe)\n",
              n, 100.0 * safe / (21.0 * n + 5.0 * (n - 1)));
  std::printf("  %-44s %10.0f ns\n", "anchor: forward kinematics to the hand", fk_ns);
  std::printf("  %-44s %10.0f ns  (%.1f x the anchor; %.2f %% of a 1 ms cycle)\n",
              "posture check (every cycle)", check_ns, check_ns / fk_ns, check_ns / 1e4);
  std::printf("  %-44s %10.0f ns  (%.1f x the anchor)\n", "path check between two poses (per pose)",
              path_ns, path_ns / fk_ns);
  return sink == 12345.0 ? 1 : 0;
}
