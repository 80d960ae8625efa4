#include "control/servo/reach_target.h"

#include <Eigen/Cholesky>

namespace cubreach::control {

Eigen::Matrix4d StereoPointProjector(const StereoRig& rig, const Eigen::Vector3d& p_Root) {
  // Central differences of the projection (1 mm: the image is near linear over it).
  constexpr double kStep = 1e-3;
  Eigen::Matrix<double, 4, 3> D;
  for (int k = 0; k < 3; ++k) {
    StereoPoint plus, minus;
    const Eigen::Vector3d dp = kStep * Eigen::Vector3d::Unit(k);
    if (!rig.ProjectBoth(p_Root + dp, &plus) || !rig.ProjectBoth(p_Root - dp, &minus))
      return Eigen::Matrix4d::Identity();
    D.col(k) << plus[0] - minus[0], plus[1] - minus[1];
    D.col(k) /= 2.0 * kStep;
  }
  const Eigen::Matrix3d DtD = D.transpose() * D;
  Eigen::LDLT<Eigen::Matrix3d> ldlt(DtD);
  if (ldlt.info() != Eigen::Success || !(DtD.determinant() > 0.0))
    return Eigen::Matrix4d::Identity();
  return D * ldlt.solve(D.transpose());
}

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
  t.servo.stereo_points |= 1u << c.palm_marker;
  t.servo.stereo_projector[static_cast<std::size_t>(c.palm_marker)] =
      StereoPointProjector(rig, t.p_RootPalm);
  if (c.orient_palm && c.back_marker != c.palm_marker && rig.ProjectBoth(t.p_RootBack, &back)) {
    const int i = FeatureIndex(c.back_marker, 0);
    t.servo.features.segment<4>(i) << back[0].x(), back[0].y(), back[1].x(), back[1].y();
    t.servo.secondary.segment<4>(i).setConstant(c.secondary_weight);
    t.servo.stereo_points |= 1u << c.back_marker;
    t.servo.stereo_projector[static_cast<std::size_t>(c.back_marker)] =
        StereoPointProjector(rig, t.p_RootBack);
  }
  t.valid = true;
  return t;
}

BallTarget MakeStandoffTarget(const StereoRig& rig, const Eigen::Vector3d& p_RootBall,
                              const Eigen::Vector3d& approach_Root, const BallTargetConfig& c) {
  BallTargetConfig farther = c;
  farther.clearance_m += c.standoff_m;
  return MakeBallTarget(rig, p_RootBall, approach_Root, farther);
}

}  // namespace cubreach::control

namespace cubreach::config {
void Schema<control::BallTargetConfig>::Describe(Fields<control::BallTargetConfig>* f) {
  using C = control::BallTargetConfig;
  f->Add("ball_radius_m", &C::ball_radius_m, "Ball radius [m]", Range{0.001, 1.0});
  f->Add("marker_radius_m", &C::marker_radius_m, "Palm marker radius [m]", Range{0.0, 0.1});
  f->Add("clearance_m", &C::clearance_m, "Gap left between the palm marker and the ball [m]",
         Range{-0.05, 0.5});
  f->Add("standoff_m", &C::standoff_m,
         "The palm's waypoint this much farther out along the approach, before the pre-grasp "
         "point (0: straight there) [m]",
         Range{0.0, 0.3});
  f->Add("standoff_px", &C::standoff_px,
         "The waypoint is passed once the palm is this close to it in both eyes [px]",
         Range{0.1, 100.0});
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
