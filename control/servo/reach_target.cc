#include "control/servo/reach_target.h"

namespace cubreach::control {

BallTarget MakeBallTarget(const StereoRig& rig, const Eigen::Vector3d& p_RootBall,
                          const Eigen::Vector3d& approach_Root, const BallTargetConfig& c) {
  BallTarget t;
  const Eigen::Vector3d a = approach_Root.normalized();
  if (!a.allFinite() || !p_RootBall.allFinite()) return t;
  t.p_RootPalm = p_RootBall + (c.ball_radius_m + c.clearance_m + c.marker_radius_m) * a;
  t.p_RootBack = t.p_RootPalm + c.back_offset_m * a;
  StereoPoint palm, back;
  if (!rig.ProjectBoth(t.p_RootPalm, &palm)) return t;
  t.servo = ServoTarget::Point(c.palm_marker, Eigen::Vector4d(palm[0].x(), palm[0].y(),
                                                              palm[1].x(), palm[1].y()));
  if (c.orient_palm && c.back_marker != c.palm_marker && rig.ProjectBoth(t.p_RootBack, &back)) {
    const int i = FeatureIndex(c.back_marker, 0);
    t.servo.features.segment<4>(i) << back[0].x(), back[0].y(), back[1].x(), back[1].y();
    t.servo.secondary.segment<4>(i).setConstant(c.secondary_weight);
  }
  t.valid = true;
  return t;
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::BallTargetConfig>::Describe(Fields<control::BallTargetConfig>* f) {
  using C = control::BallTargetConfig;
  f->Add("ball_radius_m", &C::ball_radius_m, "Ball radius [m]", Range{0.001, 1.0});
  f->Add("marker_radius_m", &C::marker_radius_m, "Palm marker radius [m]", Range{0.0, 0.1});
  f->Add("clearance_m", &C::clearance_m, "Gap left between the palm marker and the ball [m]",
         Range{-0.05, 0.5});
  f->Add("approach_world", &C::approach_world,
         "Direction from the ball towards the pre-grasp point, world frame (normalised)");
  f->Add("orient_palm", &C::orient_palm,
         "Steer the back marker behind the palm (secondary task) so the palm faces the ball");
  f->Add("back_offset_m", &C::back_offset_m, "Back marker behind the palm marker [m]",
         Range{0.0, 0.2});
  f->Add("secondary_weight", &C::secondary_weight, "Weight of the back marker's features",
         Range{0.0, 10.0});
  f->Add("palm_marker", &C::palm_marker, "Index of the palm marker (0-4)", Range{0, 4});
  f->Add("back_marker", &C::back_marker, "Index of the back marker (0-4)", Range{0, 4});
  f->Validate([](const C& c) -> std::optional<Problem> {
    const double n2 = c.approach_world[0] * c.approach_world[0] +
                      c.approach_world[1] * c.approach_world[1] +
                      c.approach_world[2] * c.approach_world[2];
    if (n2 < 1e-12) return Problem{"approach_world", "must not be the zero vector"};
    return std::nullopt;
  });
}
}  // namespace cubreach::config
