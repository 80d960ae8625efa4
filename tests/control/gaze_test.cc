// Stereo geometry and the gaze controller, against the exact kinematics: triangulation, the
// image of a sphere's centre from its outline, the head image Jacobian, and a head that turns
// until a ball is centred in both eyes (kinematic head, frames at 30 Hz with a delay).

#include <array>
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "control/gaze/gaze_controller.h"
#include "control/gaze/hand_pose.h"
#include "control/gaze/stereo_rig.h"
#include "control/gaze/view_transfer.h"
#include "control/oracle_model.h"
#include "kinematics/camera.h"
#include "kinematics/icub.h"

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;
constexpr double kDeg = std::numbers::pi / 180.0;

const std::array<double, 3> kTorso{0.0, 0.0, 0.0};
// The demo's babbling head pose.
const std::array<double, 6> kHead{-32 * kDeg, 0.0, -16 * kDeg, -25 * kDeg, 0.0, 11 * kDeg};

// A point 0.35 m ahead of the fixed rig's left eye, slightly off axis.
Eigen::Vector3d PointAhead(const StereoRig& rig, double x, double y, double z) {
  return rig.X_RootCamera[0] * Eigen::Vector3d(x, y, z);
}

TEST(StereoRig, TriangulatesExactAndNoisyPoints) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  EXPECT_NEAR(rig.baseline(), 0.068, 0.002);  // the iCub's eyes are 68 mm apart
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> lateral(-0.08, 0.08), depth(0.2, 0.6);
  std::normal_distribution<double> noise(0.0, 0.25);
  double worst_exact = 0.0, sum2_noisy = 0.0;
  int n = 0;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p = PointAhead(rig, lateral(rng), lateral(rng), depth(rng));
    StereoPoint uv;
    ASSERT_TRUE(rig.ProjectBoth(p, &uv));
    const Triangulation t = Triangulate(rig, uv);
    ASSERT_TRUE(t.valid);
    worst_exact = std::max(worst_exact, (t.p_Root - p).norm());
    EXPECT_LT(t.reprojection_rms_px, 1e-6);
    StereoPoint noisy = uv;
    for (auto& e : noisy) e += Eigen::Vector2d(noise(rng), noise(rng));
    const Triangulation tn = Triangulate(rig, noisy);
    ASSERT_TRUE(tn.valid);
    sum2_noisy += (tn.p_Root - p).squaredNorm();
    ++n;
    EXPECT_GT(tn.reprojection_rms_px, 0.0);
  }
  EXPECT_LT(worst_exact, 1e-9);
  // 0.25 px noise at ≤ 0.6 m with a 68 mm baseline: a few millimetres at most.
  EXPECT_LT(std::sqrt(sum2_noisy / n), 0.004);
}

TEST(ViewTransfer, CarriesAPointBetweenHeadPosturesWithItsDerivative) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  const StereoRig from = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  std::array<double, 6> other = kHead;
  other[0] += 5 * kDeg;
  other[2] -= 7 * kDeg;
  other[4] += 4 * kDeg;
  const StereoRig to = StereoRig::FromHead(kinematics, kTorso, other, k);
  auto features = [](const StereoRig& rig, const Eigen::Vector3d& p) {
    StereoPoint uv;
    EXPECT_TRUE(rig.ProjectBoth(p, &uv));
    return StereoFeatures(uv[0].x(), uv[0].y(), uv[1].x(), uv[1].y());
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> lateral(-0.08, 0.08), depth(0.2, 0.5);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d p = PointAhead(from, lateral(rng), lateral(rng), depth(rng));
    const StereoFeatures seen_from = features(from, p);
    StereoFeatures seen_to;
    Eigen::Matrix4d D;
    ASSERT_TRUE(TransferView(from, to, seen_from, &seen_to, &D));
    EXPECT_LT((seen_to - features(to, p)).norm(), 1e-7);
    // Moving the point moves both views consistently: D carries the one change into the other.
    for (int axis = 0; axis < 3; ++axis) {
      const Eigen::Vector3d dp = 1e-6 * Eigen::Vector3d::Unit(axis);
      const StereoFeatures ds_from = (features(from, p + dp) - features(from, p - dp)) / 2e-6;
      const StereoFeatures ds_to = (features(to, p + dp) - features(to, p - dp)) / 2e-6;
      EXPECT_LT((D * ds_from - ds_to).norm(), 1e-4 * std::max(1.0, ds_to.norm()));
    }
  }
  // Into the same eyes it is the identity.
  const Eigen::Vector3d p = PointAhead(from, 0.01, -0.02, 0.3);
  StereoFeatures same;
  ASSERT_TRUE(TransferView(from, from, features(from, p), &same));
  EXPECT_LT((same - features(from, p)).norm(), 1e-7);
  // Diverging rays (the left eye looking left, the right right) cannot be carried; the output is
  // left alone.
  StereoFeatures untouched = StereoFeatures::Constant(-1.0);
  EXPECT_FALSE(TransferView(from, to, StereoFeatures(20.0, 120.0, 300.0, 120.0), &untouched));
  EXPECT_EQ(untouched, StereoFeatures::Constant(-1.0));
}

TEST(StereoRig, RejectsParallelAndDivergingRays) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  const Eigen::Vector3d p = PointAhead(rig, 0.0, 0.0, 0.4);
  StereoPoint uv;
  ASSERT_TRUE(rig.ProjectBoth(p, &uv));
  StereoPoint diverging = uv;
  diverging[0].x() -= 60.0;  // left ray turned left, right ray right: they cross behind
  diverging[1].x() += 60.0;
  EXPECT_FALSE(Triangulate(rig, diverging).valid);
  StereoPoint nan = uv;
  nan[1].x() = NAN;
  EXPECT_FALSE(Triangulate(rig, nan).valid);
}

TEST(StereoRig, SphereCentreFromItsOutline) {
  hal::CameraIntrinsics k;
  double worst = 0.0, largest_shift = 0.0;
  for (double x : {-0.15, -0.05, 0.0, 0.1, 0.18}) {
    for (double y : {-0.1, 0.0, 0.12}) {
      const Eigen::Vector3d c(x, y, 0.4);
      kin::ImageEllipse e;
      ASSERT_TRUE(kin::ProjectSphere(k, c, 0.04, &e));
      Eigen::Vector2d centre, projected;
      double alpha = 0.0;
      ASSERT_TRUE(
          SphereCentreImage(k, e.centre, e.semi_major, e.semi_minor, e.angle, &centre, &alpha));
      ASSERT_TRUE(kin::Project(k, c, &projected));
      worst = std::max(worst, (centre - projected).norm());
      largest_shift = std::max(largest_shift, (e.centre - projected).norm());
      EXPECT_NEAR(std::sin(alpha), 0.04 / c.norm(), 1e-6);
    }
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(largest_shift, 0.3);  // the correction matters off axis
  Eigen::Vector2d out;
  EXPECT_FALSE(SphereCentreImage(k, {160, 120}, 0.0, 3.0, 0.0, &out));
}

TEST(StereoRig, HeadImageJacobianMatchesFiniteDifferences) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  const Eigen::Vector3d p = PointAhead(rig, 0.05, -0.03, 0.45);
  for (int eye = 0; eye < 2; ++eye) {
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 6> J;
    ASSERT_TRUE(HeadImageJacobian(kinematics, kTorso, kHead, eye, k, p, &uv, &J));
    Eigen::Vector2d direct;
    ASSERT_TRUE(rig.Project(p, eye, &direct));
    EXPECT_LT((uv - direct).norm(), 1e-9);
    for (int j = 0; j < 6; ++j) {
      const double h = 1e-6;
      std::array<double, 6> plus = kHead, minus = kHead;
      plus[static_cast<std::size_t>(j)] += h;
      minus[static_cast<std::size_t>(j)] -= h;
      Eigen::Vector2d up, um;
      ASSERT_TRUE(StereoRig::FromHead(kinematics, kTorso, plus, k).Project(p, eye, &up));
      ASSERT_TRUE(StereoRig::FromHead(kinematics, kTorso, minus, k).Project(p, eye, &um));
      const Eigen::Vector2d fd = (up - um) / (2 * h);
      EXPECT_LT((J.col(j) - fd).norm(), 1e-4 * std::max(1.0, fd.norm()))
          << "eye " << eye << " joint " << j;
    }
  }
}

// A head that follows its commands with a first-order lag, frames every 1/30 s delivered
// 30 ms late, the ball's image from the exact kinematics at the capture instant.
struct GazeRun {
  bool centred{false};
  double time_s{0.0};
  double final_error_px{0.0};
  double estimate_error_m{0.0};
};

GazeRun RunGaze(const Eigen::Vector3d& p_RootBall, const std::array<double, 6>& start) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  GazeController gaze;
  HeadVector lo, hi;
  const auto joints = kin::HeadBoardJoints();
  for (int j = 0; j < 6; ++j) {
    lo(j) = joints[static_cast<std::size_t>(j)].min_position + 3 * kDeg;
    hi(j) = joints[static_cast<std::size_t>(j)].max_position - 3 * kDeg;
  }
  GazeConfig config;
  gaze.Configure(kinematics, kTorso, k, lo, hi, config);
  HeadVector q, cmd;
  for (int j = 0; j < 6; ++j) q(j) = cmd(j) = start[static_cast<std::size_t>(j)];
  gaze.Start(0.0);
  const double dt = 0.002;
  const double frame_period = 1.0 / 30.0, latency = 0.03;
  std::vector<std::pair<double, BallObservation>> in_flight;
  double next_frame = 0.0;
  GazeRun run;
  for (int step = 0; step < 5000; ++step) {
    const double t = step * dt;
    if (t >= next_frame) {
      BallObservation obs;
      obs.capture_ns = static_cast<std::int64_t>(t * 1e9);
      obs.head = q;
      std::array<double, 6> qa{};
      for (int j = 0; j < 6; ++j) qa[static_cast<std::size_t>(j)] = q(j);
      const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, qa, k);
      for (int e = 0; e < 2; ++e) {
        Eigen::Vector2d uv;
        obs.seen[static_cast<std::size_t>(e)] =
            rig.Project(p_RootBall, e, &uv) && kin::InImage(k, uv);
        obs.uv[static_cast<std::size_t>(e)] = uv;
      }
      in_flight.push_back({t + latency, obs});
      next_frame += frame_period;
    }
    while (!in_flight.empty() && in_flight.front().first <= t) {
      gaze.Observe(in_flight.front().second, t);
      in_flight.erase(in_flight.begin());
    }
    HeadVector next;
    gaze.Step(t, dt, q, cmd, &next);
    if (std::getenv("GAZE_DEBUG") != nullptr && step % 100 == 0) {
      fprintf(stderr, "t=%.2f status=%s pred=(%.1f,%.1f)(%.1f,%.1f) q=%s\n", t,
              ToString(gaze.status()), gaze.predicted()[0].x(), gaze.predicted()[0].y(),
              gaze.predicted()[1].x(), gaze.predicted()[1].y(),
              [&] {
                std::string s;
                for (int j = 0; j < 6; ++j) s += std::to_string(next(j) / kDeg) + " ";
                return s;
              }()
                  .c_str());
    }
    cmd = next;
    q += (1.0 - std::exp(-dt * 60.0)) * (cmd - q);  // the motors' position loop
    if (gaze.status() == GazeStatus::kCentred) {
      run.centred = true;
      run.time_s = t;
      break;
    }
  }
  std::array<double, 6> qa{};
  for (int j = 0; j < 6; ++j) qa[static_cast<std::size_t>(j)] = q(j);
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, qa, k);
  StereoPoint uv;
  if (rig.ProjectBoth(p_RootBall, &uv)) {
    run.final_error_px = std::max((uv[0] - Eigen::Vector2d(k.cx, k.cy)).norm(),
                                  (uv[1] - Eigen::Vector2d(k.cx, k.cy)).norm());
  }
  Eigen::Vector3d mean;
  double spread = 0.0;
  int frames = 0;
  if (gaze.centred_estimate(&mean, &spread, &frames))
    run.estimate_error_m = (mean - p_RootBall).norm();
  return run;
}

TEST(GazeController, CentresTheBallInBothEyesAndTriangulatesIt) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  // Ball positions around the view of the babbling pose, seen by both eyes at the start.
  const std::array<Eigen::Vector3d, 4> balls{
      PointAhead(rig, 0.06, 0.04, 0.38), PointAhead(rig, -0.07, -0.05, 0.30),
      PointAhead(rig, 0.02, 0.08, 0.55), PointAhead(rig, -0.03, 0.0, 0.25)};
  for (const auto& p : balls) {
    const GazeRun run = RunGaze(p, kHead);
    EXPECT_TRUE(run.centred) << p.transpose();
    EXPECT_LT(run.time_s, 4.0);
    EXPECT_LT(run.final_error_px, 2.0);
    EXPECT_LT(run.estimate_error_m, 1e-3);  // exact images: only the averaging's lag remains
  }
}

TEST(GazeController, FindsThePostureThatLooksAtAPointWithoutMoving) {
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k;
  GazeController gaze;
  HeadVector lo, hi, from;
  const auto joints = kin::HeadBoardJoints();
  for (int j = 0; j < 6; ++j) {
    lo(j) = joints[static_cast<std::size_t>(j)].min_position + 3 * kDeg;
    hi(j) = joints[static_cast<std::size_t>(j)].max_position - 3 * kDeg;
    from(j) = kHead[static_cast<std::size_t>(j)];
  }
  gaze.Configure(kinematics, kTorso, k, lo, hi, GazeConfig{});
  const StereoRig rig = StereoRig::FromHead(kinematics, kTorso, kHead, k);
  // Points up to ~20° off the babbling pose's axis, some outside its images (further down, the
  // neck and the eyes' tilt run out of range).
  const std::array<Eigen::Vector3d, 5> points{
      PointAhead(rig, 0.06, 0.04, 0.38), PointAhead(rig, -0.10, -0.05, 0.30),
      PointAhead(rig, 0.12, 0.05, 0.35), PointAhead(rig, -0.03, 0.0, 0.25),
      PointAhead(rig, 0.15, -0.04, 0.45)};
  for (const auto& p : points) {
    const HeadVector q = gaze.PostureLookingAt(p, from);
    EXPECT_TRUE(((q - lo).minCoeff() >= -1e-12) && ((hi - q).minCoeff() >= -1e-12));
    std::array<double, 6> head{};
    for (int j = 0; j < 6; ++j) head[static_cast<std::size_t>(j)] = q(j);
    StereoPoint uv;
    ASSERT_TRUE(StereoRig::FromHead(kinematics, kTorso, head, k).ProjectBoth(p, &uv));
    for (const auto& e : uv)
      EXPECT_LT((e - Eigen::Vector2d(k.cx, k.cy)).norm(), 1.0)
          << (rig.X_CameraRoot[0] * p).transpose();
    EXPECT_NEAR(q(kin::kNeckRoll), from(kin::kNeckRoll), 1e-12);  // held, as the gaze holds it
  }
}

TEST(GazeController, SearchesWhenTheBallIsNeverSeen) {
  const kin::IcubKinematics kinematics;
  GazeController gaze;
  HeadVector lo = HeadVector::Constant(-1.0), hi = HeadVector::Constant(1.0);
  gaze.Configure(kinematics, kTorso, {}, lo, hi, {});
  gaze.Start(0.0);
  HeadVector q = HeadVector::Zero(), next;
  EXPECT_EQ(gaze.Step(0.0, 0.001, q, q, &next), GazeStatus::kSearching);
  EXPECT_EQ(next, q);  // holds
  BallObservation none;
  gaze.Observe(none, 0.01);
  EXPECT_EQ(gaze.Step(0.02, 0.001, q, q, &next), GazeStatus::kSearching);
  EXPECT_FALSE(gaze.ball_known());
}

// The demo's marker layout in the hand frame [m].
const std::array<Eigen::Vector3d, kNumMarkers> kHandMarkers{
    Eigen::Vector3d(0.0, 0.0, -0.003), Eigen::Vector3d(-0.01, 0.0, -0.047),
    Eigen::Vector3d(0.08, 0.0, -0.042), Eigen::Vector3d(0.0, -0.038, -0.025),
    Eigen::Vector3d(0.02, 0.034, -0.042)};

TEST(RigidHandFit, RecoversThePoseFromAnyThreeMarkersAndLocatesTheOthers) {
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() =
        Eigen::Quaterniond(
            Eigen::Vector4d(normal(rng), normal(rng), normal(rng), normal(rng)).normalized())
            .toRotationMatrix();
    X.translation() = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * 0.3;
    std::array<Eigen::Vector3d, kNumMarkers> p_Root{};
    for (std::size_t m = 0; m < p_Root.size(); ++m) p_Root[m] = X * kHandMarkers[m];
    // The palm unseen, and one more marker left out in turn.
    std::array<bool, kNumMarkers> use{false, true, true, true, true};
    use[static_cast<std::size_t>(1 + trial % 4)] = false;
    const RigidFit fit = FitRigidMotion(kHandMarkers, p_Root, use);
    ASSERT_TRUE(fit.valid);
    EXPECT_EQ(fit.points, 3);
    EXPECT_LT(fit.rms_m, 1e-12);
    EXPECT_NEAR(fit.X_RootHand.linear().determinant(), 1.0, 1e-12);  // a rotation, never a mirror
    EXPECT_LT((fit.X_RootHand * kHandMarkers[0] - p_Root[0]).norm(), 1e-12) << "the palm located";
  }
}

// A dataset babbled where the palm (marker 0) is never seen: the located palm is where the
// exact kinematics put it, at every pose with three markers or more in both eyes; a pose with
// two markers gets none, and what was observed stays as it was.
TEST(RigidHandFit, AddLocatedMarkersGivesTheNeverSeenPalmWhereTheHandPutsIt) {
  OracleModelConfig oc;
  oc.head = kHead;
  oc.p_HandMarker = {Eigen::Vector3d(0.0, 0.0, -0.003), Eigen::Vector3d(-0.01, 0.0, -0.047),
                     Eigen::Vector3d(0.08, 0.0, -0.042), Eigen::Vector3d(0.0, -0.038, -0.025),
                     Eigen::Vector3d(0.02, 0.034, -0.042)};
  OracleModel oracle(kin::IcubKinematics{}, oc);
  DatasetHeader header;
  header.robot = "oracle";
  header.joint_names = {"q0", "q1", "q2", "q3", "q4", "q5"};
  header.held_joint = {"q6", 0.0};
  header.head_rad = kHead;
  const char* names[] = {"palm", "back", "fingertips", "thumb_side", "little_side"};
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3d& p = oc.p_HandMarker[static_cast<std::size_t>(m)];
    header.markers.push_back({names[m], {p.x(), p.y(), p.z()}});
  }
  header.cameras = {DatasetCamera::FromIntrinsics(oc.intrinsics),
                    DatasetCamera::FromIntrinsics(oc.intrinsics)};
  BabblingDataset dataset(header);
  const std::array<double, 6> lo{-33, 37, 28, 70, 18, -35}, hi{-13, 57, 53, 90, 45, -5};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  constexpr int kPoses = 60;
  std::vector<FeatureVector> truth;
  const auto inside = [&](double u, double v) {
    return u >= 0 && v >= 0 && u < oc.intrinsics.width && v < oc.intrinsics.height;
  };
  for (int pose = 0; pose < kPoses; ++pose) {
    JointVector q;
    for (int j = 0; j < 6; ++j) {
      const auto k = static_cast<std::size_t>(j);
      q(j) = (lo[k] + unit(rng) * (hi[k] - lo[k])) * kDeg;
    }
    FeatureVector s;
    oracle.Predict(q, &s, nullptr);
    truth.push_back(s);
    // The last pose shows two markers only: no fit there.
    const int last_marker = pose == kPoses - 1 ? 2 : kNumMarkers - 1;
    for (int m = 1; m <= last_marker; ++m) {
      Observation o;
      o.pose = pose;
      o.marker = m;
      o.q = q;
      o.p_hand_m = header.markers[static_cast<std::size_t>(m)].p_hand_m;
      for (int e = 0; e < 2; ++e) {
        const int i = FeatureIndex(m, 2 * e);
        o.seen[static_cast<std::size_t>(e)] = inside(s(i), s(i + 1));
        o.s[static_cast<std::size_t>(2 * e)] = s(i);
        o.s[static_cast<std::size_t>(2 * e + 1)] = s(i + 1);
      }
      if (o.seen[0] || o.seen[1]) dataset.Add(o);
    }
  }
  const std::vector<Observation> observed = dataset.observations();
  const int added = AddLocatedMarkers(oracle.rig(), 0.003, &dataset);
  EXPECT_GE(added, kPoses * 3 / 4);
  ASSERT_EQ(dataset.observations().size(), observed.size() + static_cast<std::size_t>(added));
  for (std::size_t i = 0; i < observed.size(); ++i) {
    EXPECT_EQ(dataset.observations()[i].s, observed[i].s) << i;
  }
  double worst_px = 0.0;
  for (std::size_t i = observed.size(); i < dataset.observations().size(); ++i) {
    const Observation& o = dataset.observations()[i];
    EXPECT_EQ(o.marker, 0);
    EXPECT_NE(o.pose, kPoses - 1) << "two markers fit no hand";
    EXPECT_EQ(o.p_hand_m, header.markers[0].p_hand_m);
    const FeatureVector& s = truth[static_cast<std::size_t>(o.pose)];
    for (int e = 0; e < 2; ++e) {
      if (!o.seen[static_cast<std::size_t>(e)]) continue;
      const int f = FeatureIndex(0, 2 * e);
      worst_px = std::max({worst_px, std::abs(o.s[static_cast<std::size_t>(2 * e)] - s(f)),
                           std::abs(o.s[static_cast<std::size_t>(2 * e + 1)] - s(f + 1))});
    }
  }
  EXPECT_LT(worst_px, 1e-6);
}

TEST(RigidHandFit, NoisyMarkersGiveAnRmsAndTooFewOrCollinearOnesNoFit) {
  std::array<Eigen::Vector3d, kNumMarkers> p_Root = kHandMarkers;
  p_Root[2].x() += 0.002;  // 2 mm off
  const RigidFit noisy = FitRigidMotion(kHandMarkers, p_Root, {true, true, true, true, true});
  ASSERT_TRUE(noisy.valid);
  EXPECT_GT(noisy.rms_m, 1e-4);
  EXPECT_LT(noisy.rms_m, 0.002);
  EXPECT_FALSE(FitRigidMotion(kHandMarkers, p_Root, {true, true, false, false, false}).valid);
  // Three points on a line leave the rotation about it open.
  std::array<Eigen::Vector3d, kNumMarkers> line{};
  for (std::size_t m = 0; m < line.size(); ++m)
    line[m] = Eigen::Vector3d(0.01 * static_cast<double>(m), 0.0, 0.0);
  EXPECT_FALSE(FitRigidMotion(line, line, {true, true, true, false, false}).valid);
}

}  // namespace
}  // namespace cubreach::control
