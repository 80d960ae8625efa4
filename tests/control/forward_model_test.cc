// The learned forward model: the analytic Jacobian against central differences, Predict without
// allocation, the bundle file (round trip, atomic, located errors), training and its report, the
// online RLS adaptation against "rebuild after each attempt", the hand-over of adapted networks to
// the real-time reader — and, on the simulator (ODE physics, EGL rendering, the real vision
// pipeline on the rendered images, lock-step), babbling → dataset file → training → a held-out
// error below 1 px RMS per output at 320 × 240.

#include "control/forward_model.h"

#include <numbers>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <random>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "control/babbling/babbler.h"
#include "control/babbling/sobol.h"
#include "control/dataset.h"
#include "kinematics/camera.h"
#include "kinematics/frames.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"
#include "vision/color_database.h"
#include "vision/color_model.h"
#include "vision/pipeline.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::control {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
std::size_t Sz(int i) { return static_cast<std::size_t>(i); }

// ----- Exact data from the kinematics (fast, for the unit tests) -------------------------------

// The default scenario's robot, head pose, cameras and markers; marker images from the DH
// kinematics and the pinhole model (no rendering): what a perfect vision system would see.
struct Geometry {
  sim::Scenario scenario{};
  kinematics::IcubKinematics kin{sim::ScenarioKinematics(scenario.robot)};
  hal::CameraIntrinsics k{sim::EyeIntrinsics(scenario.cameras)};
  DatasetHeader header;
  std::array<Eigen::Isometry3d, 2> X_CameraWorld;
  explicit Geometry(double head_pan_offset_rad = 0.0) {
    header.robot = "default scenario (kinematics only)";
    for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) {
      if (header.joint_names.size() < 6) header.joint_names.push_back(j.name);
    }
    header.held_joint = {"r_wrist_yaw", 0.0};
    for (int i = 0; i < 6; ++i) header.head_rad[Sz(i)] = scenario.robot.head_deg[Sz(i)] * kDeg;
    header.cameras = {DatasetCamera::FromIntrinsics(k), DatasetCamera::FromIntrinsics(k)};
    for (const auto& m : scenario.robot.markers) header.markers.push_back({m.name, m.position});
    std::array<double, 6> head = header.head_rad;
    head[kinematics::kEyesVersion] += head_pan_offset_rad;  // a mis-calibrated eye, for drift
    X_CameraWorld = CamerasAt(head);
  }
  std::array<Eigen::Isometry3d, 2> CamerasAt(const std::array<double, 6>& head) const {
    std::array<Eigen::Isometry3d, 2> X;
    for (int e = 0; e < 2; ++e) {
      X[Sz(e)] = kin.X_WorldCamera(e == 0 ? kinematics::Side::kLeft : kinematics::Side::kRight,
                                   std::array<double, 3>{}, head)
                     .inverse();
    }
    return X;
  }
  // The capture a perfect camera gives at q (markers in view with a 4 px margin), with the
  // head at the header's posture.
  Capture At(const JointVector& q, std::int64_t pose) const {
    return At(q, pose, header.head_rad, X_CameraWorld);
  }
  // The same with the head at `head` (the cameras' truth, not the header's mis-calibration).
  Capture At(const JointVector& q, std::int64_t pose, const std::array<double, 6>& head) const {
    return At(q, pose, head, CamerasAt(head));
  }
  Capture At(const JointVector& q, std::int64_t pose, const std::array<double, 6>& head,
             const std::array<Eigen::Isometry3d, 2>& X_CameraWorld_at) const {
    Capture c;
    c.pose = pose;
    c.head = head;
    c.num_markers = kNumMarkers;
    std::array<double, 7> arm{};
    for (int j = 0; j < 6; ++j) {
      arm[Sz(j)] = q[j];
      c.q[Sz(j)] = q[j];
    }
    const Eigen::Isometry3d X_WorldHand =
        kin.X_WorldHand(kinematics::Side::kRight, std::array<double, 3>{}, arm);
    for (int m = 0; m < kNumMarkers; ++m) {
      const auto& p = header.markers[Sz(m)].p_hand_m;
      const Eigen::Vector3d p_World = X_WorldHand * Eigen::Vector3d(p[0], p[1], p[2]);
      for (int e = 0; e < 2; ++e) {
        Eigen::Vector2d uv;
        if (kinematics::Project(k, X_CameraWorld_at[Sz(e)] * p_World, &uv) && uv.x() > 4 &&
            uv.y() > 4 && uv.x() < k.width - 5 && uv.y() < k.height - 5) {
          c.markers[Sz(m)].seen[Sz(e)] = true;
          c.markers[Sz(m)].u_px[Sz(e)] = uv.x();
          c.markers[Sz(m)].v_px[Sz(e)] = uv.y();
        }
      }
    }
    return c;
  }
};

// The right arm's joint limits as the babbler takes them.
std::vector<hal::JointLimits> RightArmLimits() {
  std::vector<hal::JointLimits> limits;
  for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) {
    limits.push_back({j.min_position, j.max_position, 1.0});
  }
  return limits;
}

// ∂s/∂q by central differences of Predict (which must not need the Jacobian to give s).
FeatureJacobian CentralDifferences(FeatureModel* model, const JointVector& q, double h = 1e-6) {
  FeatureJacobian fd;
  for (int j = 0; j < kNumModelJoints; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    FeatureVector sp, sm;
    model->Predict(qp, &sp, nullptr);
    model->Predict(qm, &sm, nullptr);
    fd.col(j) = (sp - sm) / (2 * h);
  }
  return fd;
}

// Babbling on the kinematics: Sobol' poses of the default box.
BabblingDataset KinematicDataset(const Geometry& g, int poses, std::int64_t first = 0) {
  BabblingConfig bc;
  Babbler b(bc, RightArmLimits());
  BabblingDataset d(g.header, "kinematics");
  for (std::int64_t i = first; i < first + poses; ++i) {
    const Capture c = g.At(b.PoseAt(i), i);
    if (c.num_seen() > 0) d.Add(c);
  }
  return d;
}

// One small trained model shared by the unit tests (trained once: ~1 s).
const ForwardModelBundle& SmallBundle() {
  static const ForwardModelBundle bundle = [] {
    Geometry g;
    TrainForwardOptions o;
    o.epochs = 5;
    o.max_rules = 25;
    return TrainForwardModel(KinematicDataset(g, 400), o);
  }();
  return bundle;
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           fmt::format("cubreach_fm_test_{}_{}", ::getpid(),
                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// ----- Jacobian, allocation ----------------------------------------------------------------------

TEST(ForwardModelTest, JacobianMatchesCentralDifferences) {
  ForwardModel model(SmallBundle());
  const Babbler b(BabblingConfig{}, [] {
    std::vector<hal::JointLimits> l;
    for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) l.push_back({j.min_position, j.max_position, 1.0});
    return l;
  }());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 40; ++trial) {
    JointVector q;
    for (int j = 0; j < 6; ++j) q[j] = b.box_min()[j] + u(rng) * (b.box_max()[j] - b.box_min()[j]);
    FeatureVector s;
    FeatureJacobian J;
    model.Predict(q, &s, &J);
    ASSERT_TRUE(s.allFinite());
    const FeatureJacobian fd = CentralDifferences(&model, q);
    for (int j = 0; j < 6; ++j) {
      for (int r = 0; r < kNumFeatures; ++r) {
        const double err = std::fabs(J(r, j) - fd(r, j));
        worst = std::max(worst, err / std::max(1.0, std::fabs(fd(r, j))));
        EXPECT_NEAR(J(r, j), fd(r, j), 1e-5 * std::max(1.0, std::fabs(fd(r, j)))) << "row " << r << " joint " << j;
      }
    }
    // Predict without a Jacobian gives the same features.
    FeatureVector s2;
    model.Predict(q, &s2, nullptr);
    EXPECT_EQ(s, s2);
  }
  EXPECT_LT(worst, 1e-5);
  // The Jacobian is not trivially zero: the hand moves in the images when the shoulder does.
  FeatureVector s;
  FeatureJacobian J;
  model.Predict(0.5 * (b.box_min() + b.box_max()), &s, &J);
  EXPECT_GT(J.col(0).norm(), 50.0);  // px/rad
}

TEST(ForwardModelTest, PredictAllocatesNothing) {
  ForwardModel model(SmallBundle());
  JointVector q;
  q << -0.8, 0.6, 0.6, 1.2, -0.2, -0.3;
  FeatureVector s;
  FeatureJacobian J;
  model.Predict(q, &s, &J);  // warm
  test_support::ResetCountedAllocations();
  test_support::CountAllocations(true);
  double sum = 0.0;
  for (int i = 0; i < 2000; ++i) {
    q[0] += 1e-5;
    model.Predict(q, &s, &J);
    sum += s[0] + J(3, 2);
    Eigen::Vector4d uv;
    Eigen::Matrix<double, 4, kNumModelJoints> d;
    model.PredictPoint(q, Eigen::Vector3d(0.01, 0.0, -0.02), &uv, &d);
    sum += uv[1];
  }
  test_support::CountAllocations(false);
  EXPECT_EQ(test_support::CountedAllocations(), 0);
  EXPECT_TRUE(std::isfinite(sum));
  EXPECT_GT(model.last_min_firing(), 0.0);
}

TEST(ForwardModelTest, PredictPointAgreesWithPredict) {
  ForwardModel model(SmallBundle());
  JointVector q;
  q << -0.9, 0.5, 0.5, 1.3, -0.1, -0.4;
  FeatureVector s;
  FeatureJacobian J;
  model.Predict(q, &s, &J);
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& p = model.setup().markers[Sz(m)].p_hand_m;
    Eigen::Vector4d uv;
    Eigen::Matrix<double, 4, kNumModelJoints> d;
    model.PredictPoint(q, Eigen::Vector3d(p[0], p[1], p[2]), &uv, &d);
    for (int f = 0; f < 4; ++f) {
      EXPECT_EQ(uv[f], s[FeatureIndex(m, f)]);
      for (int j = 0; j < 6; ++j) EXPECT_EQ(d(f, j), J(FeatureIndex(m, f), j));
    }
  }
  JointVector bad = q;
  bad[2] = std::numeric_limits<double>::quiet_NaN();
  model.Predict(bad, &s, &J);
  EXPECT_TRUE(std::isnan(s[0]));
}

// ----- Training ------------------------------------------------------------------------------------

TEST(ForwardModelTest, TrainingReportsProgressAndItsFigures) {
  Geometry g;
  const BabblingDataset data = KinematicDataset(g, 300);
  std::vector<TrainProgress> progress;
  TrainForwardOptions o;
  o.epochs = 4;
  o.max_rules = 15;
  o.on_progress = [&](const TrainProgress& p) { progress.push_back(p); };
  const ForwardModelBundle b = TrainForwardModel(data, o);
  ASSERT_FALSE(progress.empty());
  EXPECT_EQ(progress.front().stage, TrainProgress::Stage::kSplitting);
  EXPECT_EQ(progress.back().stage, TrainProgress::Stage::kDone);
  EXPECT_EQ(progress.back().fraction, 1.0);
  int epochs_reported = 0;
  for (std::size_t i = 1; i < progress.size(); ++i) {
    EXPECT_GE(progress[i].fraction, progress[i - 1].fraction - 1e-12);
    if (progress[i].stage == TrainProgress::Stage::kTraining) {
      ++epochs_reported;
      EXPECT_TRUE(progress[i].check_rmse_px.has_value());
      EXPECT_THAT(progress[i].Describe(), HasSubstr("held out"));
    }
  }
  EXPECT_EQ(epochs_reported, 4 * 4);
  const TrainingReport& r = b.report;
  EXPECT_EQ(r.data_hash, data.Hash());
  EXPECT_EQ(r.poses, data.num_poses());
  EXPECT_EQ(r.check_poses, static_cast<int>(std::floor(0.2 * data.num_poses())));
  for (int f = 0; f < 4; ++f) {
    const OutputReport& o4 = r.outputs[Sz(f)];
    EXPECT_EQ(o4.name, kOutputNames[Sz(f)]);
    EXPECT_GT(o4.rules, 0);
    EXPECT_LE(o4.rules, 15);
    EXPECT_GT(o4.check_samples, 0);
    EXPECT_EQ(o4.epochs_run, 4);
    EXPECT_EQ(o4.check_curve.size(), 4u);
    // The held-out figure in the report is the model's error on the held-out poses.
    EXPECT_GT(o4.check_rmse_px, 0.0);
    EXPECT_LT(o4.check_rmse_px, 5.0);
    EXPECT_GE(o4.check_max_error_px, o4.check_rmse_px);
  }
  EXPECT_THAT(r.ToText(), HasSubstr("u_right"));
}

// A daemon stopping while it trains waits for no more than the step that runs (cubreachd's
// SIGTERM): a stop asked after the first network's first epoch trains nothing further.
TEST(ForwardModelTest, AStopEndsTheTrainingAtItsNextStep) {
  Geometry g;
  const BabblingDataset data = KinematicDataset(g, 300);
  std::stop_source stop;
  TrainForwardOptions o;
  o.epochs = 4;
  o.max_rules = 15;
  o.stop = stop.get_token();
  int epochs_reported = 0;
  o.on_progress = [&](const TrainProgress& p) {
    if (p.stage != TrainProgress::Stage::kTraining) return;
    ++epochs_reported;
    stop.request_stop();
  };
  const ForwardModelBundle b = TrainForwardModel(data, o);
  EXPECT_EQ(epochs_reported, 1);
  EXPECT_EQ(b.report.outputs[0].epochs_run, 1);
  EXPECT_EQ(b.networks[1].num_rules(), 0) << "v_left was not trained";
  EXPECT_THAT(b.report.notes,
              testing::Contains(HasSubstr("training stopped on request before v_left")));
}

TEST(ForwardModelTest, HeldOutErrorShrinksWithMoreBabbling) {
  Geometry g;
  TrainForwardOptions o;
  o.epochs = 5;
  o.max_rules = 40;
  const BabblingDataset test = KinematicDataset(g, 400, 100000);  // other poses of the box
  const auto small = EvaluateForwardModel(TrainForwardModel(KinematicDataset(g, 100), o), test);
  const auto large = EvaluateForwardModel(TrainForwardModel(KinematicDataset(g, 800), o), test);
  for (int f = 0; f < 4; ++f) EXPECT_LT(large[Sz(f)], small[Sz(f)]) << kOutputNames[Sz(f)];
}

TEST(ForwardModelTest, TrainingRefusesUnusableData) {
  Geometry g;
  BabblingDataset few = KinematicDataset(g, 5);
  try {
    TrainForwardModel(few);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("training observations"));
  }
  DatasetHeader four = g.header;
  four.markers.pop_back();
  EXPECT_THROW(TrainForwardModel(BabblingDataset(four)), std::invalid_argument);
  TrainForwardOptions o;
  o.check_fraction = 1.0;
  EXPECT_THROW(TrainForwardModel(KinematicDataset(g, 100), o), std::invalid_argument);
}

// ----- Every head posture ------------------------------------------------------------------------

// Random head postures around the default scenario's, within which the default box's hand stays
// (mostly) in view: neck pitch ±6°, neck yaw ±8°, eyes tilt and version ±5° [rad].
std::array<double, 6> RandomHead(const Geometry& g, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::array<double, 6> head = g.header.head_rad;
  head[0] += 6.0 * kDeg * u(*rng);
  head[2] += 8.0 * kDeg * u(*rng);
  head[3] += 5.0 * kDeg * u(*rng);
  head[4] += 5.0 * kDeg * u(*rng);
  return head;
}

// Babbling on the kinematics with the head at a new random posture for every pose: a
// version-2 dataset whose reference view is the header's head.
BabblingDataset KinematicHeadMovingDataset(const Geometry& g, int poses, std::uint64_t seed,
                                           std::int64_t first = 0) {
  BabblingConfig bc;
  Babbler b(bc, RightArmLimits());
  DatasetHeader header = g.header;
  header.SetHeadMoves(true);
  BabblingDataset d(header, "kinematics, head moving");
  std::mt19937_64 rng(seed);
  for (std::int64_t i = first; i < first + poses; ++i) {
    const Capture c = g.At(b.PoseAt(i), i, RandomHead(g, &rng));
    if (c.num_seen() > 0) d.Add(c);
  }
  return d;
}

// RMS over every marker coordinate seen of (model − the exact projection) on fresh uniform
// poses of the default box, each at its own random head posture (markers the truth has in both
// eyes). `follow_head` false: the model is not told where the head is.
double TrueErrorOverHeadPostures(ForwardModel* model, const Geometry& g, bool follow_head,
                                 int poses = 200) {
  const Babbler b(BabblingConfig{}, RightArmLimits());
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double sum = 0.0;
  int count = 0;
  for (int i = 0; i < poses; ++i) {
    JointVector q;
    for (int j = 0; j < 6; ++j) q[j] = b.box_min()[j] + u(rng) * (b.box_max()[j] - b.box_min()[j]);
    const std::array<double, 6> head = RandomHead(g, &rng);
    const Capture truth = g.At(q, i, head);
    EXPECT_EQ(model->SetHead(follow_head ? head : g.header.head_rad), true);
    FeatureVector s;
    model->Predict(q, &s, nullptr);
    for (int m = 0; m < kNumMarkers; ++m) {
      const MarkerCapture& t = truth.markers[Sz(m)];
      if (!t.seen[0] || !t.seen[1]) continue;
      for (int e = 0; e < 2; ++e) {
        const double du = s[FeatureIndex(m, 2 * e)] - t.u_px[Sz(e)];
        const double dv = s[FeatureIndex(m, 2 * e + 1)] - t.v_px[Sz(e)];
        sum += du * du + dv * dv;
        count += 2;
      }
    }
  }
  EXPECT_GT(count, poses * 10);  // most markers in view
  return std::sqrt(sum / std::max(count, 1));
}

TEST(HeadPostureTest, TheVersionTwoDatasetCarriesTheHeadOfEveryRow) {
  const Geometry g;
  const BabblingDataset d = KinematicHeadMovingDataset(g, 20, 5);
  const BabblingDataset back = ParseBabblingDataset(d.ToText(), "round trip");
  ASSERT_EQ(back.observations().size(), d.observations().size());
  EXPECT_TRUE(back.header().head_moves());
  EXPECT_EQ(back.Hash(), d.Hash());
  bool some_other = false;
  for (std::size_t i = 0; i < d.observations().size(); ++i) {
    for (std::size_t h = 0; h < 6; ++h) {
      EXPECT_NEAR(back.observations()[i].head[h], d.observations()[i].head[h], 1e-12);
    }
    some_other = some_other || back.observations()[i].head != g.header.head_rad;
  }
  EXPECT_TRUE(some_other);
  // A version-1 file's rows are at the header's head.
  const BabblingDataset fixed = KinematicDataset(g, 5);
  const BabblingDataset fixed_back = ParseBabblingDataset(fixed.ToText(), "v1");
  for (const Observation& o : fixed_back.observations()) {
    EXPECT_EQ(o.head, g.header.head_rad);
  }
  // Learning from it needs the eyes' kinematics.
  EXPECT_THROW(TrainForwardModel(KinematicHeadMovingDataset(g, 200, 5)), std::invalid_argument);
}

TEST(HeadPostureTest, JacobianAtAnotherHeadPostureMatchesCentralDifferences) {
  const Geometry g;
  ForwardModel model(SmallBundle());
  model.EnableHeadTransfer(g.kin);
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    ASSERT_TRUE(model.SetHead(RandomHead(g, &rng)));
    JointVector q;
    q << -0.4 + 0.01 * trial, 0.8, 0.7, 1.4, 0.5, -0.3;
    FeatureVector s;
    FeatureJacobian J;
    model.Predict(q, &s, &J);
    ASSERT_TRUE(s.allFinite());
    const FeatureJacobian fd = CentralDifferences(&model, q);
    for (int j = 0; j < 6; ++j) {
      for (int r = 0; r < kNumFeatures; ++r) {
        // The transfer's derivative is the triangulation's Gauss–Newton step: exact when the
        // four predicted coordinates agree on one point, within ~0.5 % for the networks' ~1 px
        // disagreement.
        EXPECT_NEAR(J(r, j), fd(r, j), 0.02 * std::max(1.0, std::fabs(fd(r, j))))
            << "row " << r << " joint " << j;
      }
    }
    // PredictPoint carries its output the same way.
    Eigen::Vector4d uv;
    const auto& p = g.header.markers[2].p_hand_m;
    model.PredictPoint(q, Eigen::Vector3d(p[0], p[1], p[2]), &uv, nullptr);
    for (int f = 0; f < 4; ++f) EXPECT_NEAR(uv[f], s[FeatureIndex(2, f)], 1e-9);
  }
  // At the reference posture the transfer is the identity, bit for bit.
  ForwardModel plain(SmallBundle());
  ASSERT_TRUE(model.SetHead(g.header.head_rad));
  JointVector q;
  q << -0.4, 0.8, 0.7, 1.4, 0.5, -0.3;
  FeatureVector a, b;
  model.Predict(q, &a, nullptr);
  plain.Predict(q, &b, nullptr);
  EXPECT_EQ(a, b);
  // Without the eyes' kinematics a model knows its reference posture only.
  EXPECT_TRUE(plain.SetHead(g.header.head_rad));
  EXPECT_FALSE(plain.SetHead(RandomHead(g, &rng)));
}

// The measurement behind the design (docs/forward-model.md): the held-out error in the images
// at random head postures, of the model that ignores the head, of the same networks carried
// through the eyes' kinematics, and of networks learnt from babbling with the head moving.
TEST(HeadPostureTest, TheModelIsValidAtEveryHeadPostureThroughTheEyesKinematics) {
  const Geometry g;
  TrainForwardOptions o;
  o.epochs = 5;
  o.max_rules = 25;
  o.eye_kinematics = &g.kin;
  ForwardModel fixed_head(TrainForwardModel(KinematicDataset(g, 400), o));
  const double ignoring_head = TrueErrorOverHeadPostures(&fixed_head, g, false);
  fixed_head.EnableHeadTransfer(g.kin);
  const double carried = TrueErrorOverHeadPostures(&fixed_head, g, true);
  const ForwardModelBundle moving_bundle = TrainForwardModel(KinematicHeadMovingDataset(g, 400, 11), o);
  ForwardModel head_moving(moving_bundle);
  head_moving.EnableHeadTransfer(g.kin);
  const double learnt_moving = TrueErrorOverHeadPostures(&head_moving, g, true);
  // The at-reference error of the same fixed-head networks, for scale.
  ForwardModel reference(fixed_head.bundle());
  const double at_reference = [&] {
    const BabblingDataset fresh = KinematicDataset(g, 200, 5000);
    const auto rmse = EvaluateForwardModel(reference.bundle(), fresh);
    double s2 = 0.0;
    for (double r : rmse) s2 += r * r;
    return std::sqrt(s2 / 4.0);
  }();
  std::printf("true RMS over random head postures: ignoring the head %.2f px, carried %.3f px, "
              "learnt with the head moving %.3f px (at the reference posture %.3f px)\n",
              ignoring_head, carried, learnt_moving, at_reference);
  EXPECT_GT(ignoring_head, 10.0);
  EXPECT_LT(carried, 1.5 * at_reference + 0.1);
  EXPECT_LT(learnt_moving, 1.5 * at_reference + 0.1);
  // EvaluateForwardModel measures a head-moving dataset in the images its rows were taken in.
  const BabblingDataset moving_check = KinematicHeadMovingDataset(g, 200, 12, 6000);
  const auto moving_rmse = EvaluateForwardModel(moving_bundle, moving_check, &g.kin);
  for (double r : moving_rmse) EXPECT_LT(r, 1.5 * at_reference + 0.1);
  EXPECT_THROW(EvaluateForwardModel(moving_bundle, moving_check), std::invalid_argument);
}

// ----- Bundle file ---------------------------------------------------------------------------------

TEST_F(TempDir, BundleRoundTripPredictsIdentically) {
  const fs::path file = dir_ / "model.json";
  SaveForwardModel(file, SmallBundle());
  SaveForwardModel(file, SmallBundle());  // replaces atomically
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
  auto loaded = ForwardModel::Load(file);
  ForwardModel original(SmallBundle());
  EXPECT_FALSE(loaded->setup().Difference(SmallBundle().setup, 0.0).has_value());
  const TrainingReport& r = loaded->bundle().report;
  EXPECT_EQ(r.data_hash, SmallBundle().report.data_hash);
  for (int f = 0; f < 4; ++f) {
    EXPECT_EQ(r.outputs[Sz(f)].check_rmse_px, SmallBundle().report.outputs[Sz(f)].check_rmse_px);
    EXPECT_EQ(r.outputs[Sz(f)].check_curve, SmallBundle().report.outputs[Sz(f)].check_curve);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 0.3);
  for (int t = 0; t < 20; ++t) {
    JointVector q;
    q << -0.9 + n(rng), 0.6 + n(rng), 0.6 + n(rng), 1.2 + n(rng), n(rng), -0.3 + n(rng);
    FeatureVector a, b;
    FeatureJacobian Ja, Jb;
    original.Predict(q, &a, &Ja);
    loaded->Predict(q, &b, &Jb);
    EXPECT_EQ(a, b);  // bit-exact: every number is written to read back exactly
    EXPECT_EQ(Ja, Jb);
  }
}

TEST_F(TempDir, BadBundlesAreLocated) {
  const std::string good = ForwardModelToJson(SmallBundle());
  auto error_of = [&](const std::string& text) -> std::string {
    try {
      ForwardModelFromJson(text, "model.json");
    } catch (const ForwardModelFileError& e) {
      return e.what();
    }
    return "accepted";
  };
  // Syntax: line and column.
  std::string broken = good;
  broken.insert(broken.find("\"setup\""), "}");
  const std::string syntax = error_of(broken);
  EXPECT_THAT(syntax, ::testing::MatchesRegex("model\\.json:[0-9]+:[0-9]+: not valid JSON.*"));
  // Values: the JSON pointer.
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const std::size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    return t;
  };
  EXPECT_THAT(error_of(replace("\"cubreach-forward-model\"", "\"something\"")), HasSubstr("model.json: /format"));
  EXPECT_THAT(error_of(replace("\"version\": 1", "\"version\": 7")), HasSubstr("/version"));
  EXPECT_THAT(error_of(replace("\"head_rad\"", "\"head_deg\"")), HasSubstr("/setup: missing key 'head_rad'"));
  EXPECT_THAT(error_of(replace("\"width\": 320", "\"width\": -3")), HasSubstr("/setup/cameras/0/width"));
  EXPECT_THAT(error_of(replace("\"u_right\"", "\"u_rite\"")), HasSubstr("/networks: missing key 'u_right'"));
  // A bad value inside a network names the network and the place in it.
  const std::string net_error = error_of(replace("\"type\": \"gauss\"", "\"type\": \"triangle\""));
  EXPECT_THAT(net_error, HasSubstr("model.json: /networks/u_left"));
  EXPECT_THAT(net_error, HasSubstr("/mfs/"));
  // A missing file.
  try {
    LoadForwardModel(dir_ / "none.json");
    FAIL();
  } catch (const ForwardModelFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("none.json: cannot open"));
  }
}

// ----- Online adaptation ---------------------------------------------------------------------------

// A reaching attempt in the changed world: a straight joint-space path between two poses of the box,
// one capture every `step` of the path (a 30 Hz camera on a ~2 s reach).
std::vector<Capture> Attempt(const Geometry& world, const JointVector& from, const JointVector& to,
                             int frames, std::int64_t first_pose) {
  std::vector<Capture> out;
  for (int i = 0; i < frames; ++i) {
    const double t = static_cast<double>(i) / (frames - 1);
    out.push_back(world.At(from + t * (to - from), first_pose + i));
  }
  return out;
}

double MeanError(ForwardModel* model, const std::vector<Capture>& frames) {
  double sum = 0.0;
  int n = 0;
  for (const Capture& c : frames) {
    JointVector q;
    for (int j = 0; j < 6; ++j) q[j] = c.q[Sz(j)];
    FeatureVector s;
    model->Predict(q, &s, nullptr);
    for (int m = 0; m < kNumMarkers; ++m) {
      for (int e = 0; e < 2; ++e) {
        if (!c.markers[Sz(m)].seen[Sz(e)]) continue;
        sum += std::hypot(s[FeatureIndex(m, 2 * e)] - c.markers[Sz(m)].u_px[Sz(e)],
                          s[FeatureIndex(m, 2 * e + 1)] - c.markers[Sz(m)].v_px[Sz(e)]);
        ++n;
      }
    }
  }
  return n > 0 ? sum / n : 0.0;
}

TEST(AdaptationTest, OnlineRlsDoesAtLeastAsWellAsRebuildingAfterEachAttempt) {
  // The model is trained in one world; the robot then reaches in a world whose eyes are turned by
  // 1.5° (a recalibration the model does not know about). Two ways to keep up:
  //  - rebuild: after each attempt, train a new model from scratch on all data so far
  //    (babbling + every attempt's frames), the follow-up to D3.5's update rule;
  //  - online: RLS with forgetting on every frame, as it arrives.
  // Each attempt is scored by the model's mean prediction error on it *while it runs* (what the
  // servo's estimator lives with), and after the last attempt on a fresh attempt.
  const Geometry trained_world;
  const Geometry world(1.5 * kDeg);
  BabblingDataset all = KinematicDataset(trained_world, 500);
  TrainForwardOptions topt;
  topt.epochs = 3;
  topt.max_rules = 25;
  topt.num_threads = 2;
  auto rebuilt = std::make_unique<ForwardModel>(TrainForwardModel(all, topt));
  auto online = std::make_unique<ForwardModel>(rebuilt->bundle());
  AdaptationOptions aopt;
  ForwardModelAdapter adapter(online.get(), aopt, &all);

  const Babbler b(BabblingConfig{}, [] {
    std::vector<hal::JointLimits> l;
    for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) l.push_back({j.min_position, j.max_position, 1.0});
    return l;
  }());
  const int kAttempts = 4;
  double rebuild_sum = 0.0, online_sum = 0.0, first_online = 0.0, first_rebuild = 0.0;
  for (int a = 0; a < kAttempts; ++a) {
    const std::vector<Capture> frames =
        Attempt(world, b.PoseAt(5000 + 2 * a), b.PoseAt(5001 + 2 * a), 60, 1'000'000 + 1000 * a);
    // Online: predict each frame with the model as it stands, then learn from it.
    double online_err = 0.0;
    for (const Capture& c : frames) {
      online_err += MeanError(online.get(), {c});
      ASSERT_TRUE(adapter.Post(c));
      adapter.Process();
    }
    online_err /= static_cast<double>(frames.size());
    const double rebuild_err = MeanError(rebuilt.get(), frames);
    if (a == 0) {
      first_online = online_err;
      first_rebuild = rebuild_err;
    }
    rebuild_sum += rebuild_err;
    online_sum += online_err;
    // Rebuild after the attempt, from everything so far.
    for (const Capture& c : frames) all.Add(c);
    rebuilt = std::make_unique<ForwardModel>(TrainForwardModel(all, topt));
  }
  // Before any adaptation both models are the same and wrong by several pixels.
  EXPECT_GT(first_rebuild, 3.0);
  EXPECT_LT(first_online, first_rebuild);  // online already improves within the first attempt
  EXPECT_LE(online_sum, rebuild_sum);
  // A fresh attempt after all of them.
  const std::vector<Capture> fresh = Attempt(world, b.PoseAt(7000), b.PoseAt(7001), 60, 9'000'000);
  const double online_after = MeanError(online.get(), fresh);
  const double rebuilt_after = MeanError(rebuilt.get(), fresh);
  EXPECT_LE(online_after, rebuilt_after * 1.05 + 0.05)
      << "online " << online_after << " px, rebuilt " << rebuilt_after << " px";
  EXPECT_LT(online_after, 0.5 * first_rebuild);
  const AdaptationStats s = adapter.stats();
  EXPECT_EQ(s.frames, 60 * kAttempts);
  EXPECT_GT(s.updates, 0);
  EXPECT_EQ(s.rejected, 0);
  EXPECT_EQ(s.dropped, 0);
  EXPECT_GE(s.published, 1);
}

TEST(AdaptationTest, AdaptedNetworksReachTheRealTimeReaderWithoutBlocking) {
  // One thread plays the RT loop (Predict every "cycle", Post a capture now and then); another
  // runs the adapter. The reader must see the versions increase and never allocate.
  const Geometry world(1.0 * kDeg);
  ForwardModel model(SmallBundle());
  ForwardModelAdapter adapter(&model);
  const Babbler b(BabblingConfig{}, [] {
    std::vector<hal::JointLimits> l;
    for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) l.push_back({j.min_position, j.max_position, 1.0});
    return l;
  }());
  std::vector<Capture> frames = Attempt(world, b.PoseAt(11), b.PoseAt(12), 40, 0);
  std::atomic<bool> stop{false};
  // The adapter's stats belong to its thread: it reports them after each Process, published
  // first (a reader that saw a frame counted before its publication stopped too early).
  std::atomic<std::int64_t> frames_done{0}, published{0};
  std::thread supervisor([&] {
    auto process = [&] {
      adapter.Process();
      const AdaptationStats a = adapter.stats();
      published.store(a.published);
      frames_done.store(a.frames);
    };
    while (!stop.load()) {
      process();
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    process();
  });
  std::uint64_t last_version = 0;
  int version_changes = 0;
  long allocations = 0;
  FeatureVector s;
  FeatureJacobian J;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  std::size_t next = 0;
  // Until every frame is posted and processed, and the reader has seen the last publication.
  auto pending = [&] {
    return next < frames.size() || frames_done.load() < static_cast<std::int64_t>(frames.size()) ||
           last_version < static_cast<std::uint64_t>(published.load());
  };
  while (pending() && std::chrono::steady_clock::now() < deadline) {
    test_support::ResetCountedAllocations();
    test_support::CountAllocations(true);
    for (int cycle = 0; cycle < 20; ++cycle) {
      JointVector q;
      const Capture& c = frames[std::min(next, frames.size() - 1)];
      for (int j = 0; j < 6; ++j) q[j] = c.q[Sz(j)];
      model.Predict(q, &s, &J);
    }
    if (next < frames.size() && adapter.Post(frames[next])) ++next;
    test_support::CountAllocations(false);
    allocations += test_support::CountedAllocations();
    if (model.current().version != last_version) {
      EXPECT_GT(model.current().version, last_version);
      last_version = model.current().version;
      ++version_changes;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  stop.store(true);
  supervisor.join();
  EXPECT_EQ(next, frames.size());
  EXPECT_GT(version_changes, 0);
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(adapter.stats().frames, static_cast<std::int64_t>(frames.size()));
}

TEST(AdaptationTest, OutliersAreNotLearnt) {
  const Geometry g;
  ForwardModel model(SmallBundle());
  ForwardModelAdapter adapter(&model);
  const Babbler b(BabblingConfig{}, [] {
    std::vector<hal::JointLimits> l;
    for (const auto& j : kinematics::ArmBoardJoints(kinematics::Side::kRight)) l.push_back({j.min_position, j.max_position, 1.0});
    return l;
  }());
  Capture c = g.At(b.PoseAt(3), 3);
  for (auto& m : c.markers) m.u_px = {m.u_px[0] + 80.0, m.u_px[1] + 80.0};  // a wrong blob
  adapter.Update(c);
  EXPECT_EQ(adapter.stats().updates, 0);
  EXPECT_GT(adapter.stats().outliers, 0);
  EXPECT_THROW(ForwardModelAdapter(&model, AdaptationOptions{.forgetting_factor = 1.5}),
               std::invalid_argument);
}

// ----- On the simulator ----------------------------------------------------------------------------

#if defined(__SANITIZE_ADDRESS__)
constexpr int kDefaultSimPoses = 300;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr int kDefaultSimPoses = 300;
#else
constexpr int kDefaultSimPoses = 1500;
#endif
#else
constexpr int kDefaultSimPoses = 1500;
#endif

int SimPoses() {
  if (const char* env = std::getenv("CUBREACH_LEARNING_SIM_POSES")) return std::max(50, std::atoi(env));
  return kDefaultSimPoses;
}

// Learns each object's colour from rendered images, with masks from the ground truth (the disc
// each marker covers, shrunk by a pixel), as D3.5's colour database is learnt from images of the
// objects: the arm visits a few poses of the box and every view where an object is wholly visible
// contributes its pixels. Returns the colour names in pipeline order (the ball first when it was
// seen, then the markers).
std::vector<std::string> LearnSceneColours(sim::Simulation* simulation, hal::Robot* robot,
                                           sim::Renderer* renderer, hal::JointGroup* arm,
                                           const Babbler& babbler, vision::ColorDatabase* db) {
  sim::World& world = simulation->world();
  const int num_markers = static_cast<int>(world.scenario().robot.markers.size());
  std::vector<std::vector<cv::Mat>> images(Sz(num_markers + 1)), masks(Sz(num_markers + 1));
  sim::ScenePose pose;
  sim::GroundTruth truth = world.MakeGroundTruth();
  for (int view = 0; view < 9; ++view) {
    std::array<double, 7> target{};
    if (view < 8) {
      const JointVector q = babbler.PoseAt(97 * view + 3);
      for (int j = 0; j < 6; ++j) target[Sz(j)] = q[j];
      target[6] = babbler.wrist_yaw();
    } else {
      // The palm turned towards the eyes: over the babbling box it faces the table.
      const double deg = std::numbers::pi / 180.0;
      target = {-23 * deg, 47 * deg, 43 * deg, 80 * deg, -45 * deg, -25 * deg, 5 * deg};
    }
    arm->WritePositions(target);
    for (int t = 0; t < 1500; ++t) robot->Step(1'000'000);
    world.CapturePose(&pose);
    world.ComputeGroundTruth(&truth);
    cv::Mat left, right;
    renderer->RenderStereo(pose, &left, &right);
    const hal::CameraIntrinsics& k = truth.intrinsics;
    for (int i = 0; i <= num_markers; ++i) {
      const sim::PointTruth& p = i == 0 ? static_cast<const sim::PointTruth&>(truth.ball)
                                        : static_cast<const sim::PointTruth&>(truth.markers[Sz(i - 1)]);
      const double radius = i == 0 ? truth.ball.radius : truth.markers[Sz(i - 1)].radius;
      if (i == 0 && !truth.ball.present) continue;
      for (int e = 0; e < 2; ++e) {
        if (!p.visible(e == 0 ? hal::Eye::kLeft : hal::Eye::kRight)) continue;
        const double z = (truth.X_WorldCamera[Sz(e)].inverse() * p.p_World).z();
        const double r_px = k.fx * radius / z - 1.0;
        const Eigen::Vector2d& uv = p.uv[Sz(e)];
        if (r_px < 2.0 || uv.x() < r_px + 2 || uv.y() < r_px + 2 || uv.x() > k.width - r_px - 3 ||
            uv.y() > k.height - r_px - 3) {
          continue;
        }
        cv::Mat mask = cv::Mat::zeros(left.size(), CV_8UC1);
        cv::circle(mask, cv::Point(static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y()))),
                   static_cast<int>(r_px), cv::Scalar(255), cv::FILLED);
        images[Sz(i)].push_back(e == 0 ? left.clone() : right.clone());
        masks[Sz(i)].push_back(mask);
      }
    }
  }
  std::vector<std::string> names;
  for (int i = 0; i <= num_markers; ++i) {
    const std::string name = i == 0 ? "ball" : world.scenario().robot.markers[Sz(i - 1)].name;
    if (images[Sz(i)].empty()) {
      if (i == 0) continue;  // no ball in view: the pipeline looks for the markers only
      throw std::runtime_error("colour learning: marker " + name + " never in view");
    }
    cv::Mat all_images, all_masks;
    cv::hconcat(images[Sz(i)], all_images);
    cv::hconcat(masks[Sz(i)], all_masks);
    db->Put(vision::LearnColor(all_images, all_masks, name));
    names.push_back(name);
  }
  return names;
}

// The model's error where it matters, computed without the trainer: the arm is driven to fresh
// poses (uniform in the babbling box, a seed of their own, none of them babbled) and the
// model's prediction from the encoders is compared with the simulator's true projection of
// each marker (its physics pose through the eyes' cameras), in every eye that sees it.
struct TrueError {
  std::array<double, kFeaturesPerMarker> rmse_px{};
  double max_px{0.0};
  int samples{0};  ///< (marker, eye) pairs compared
};

TrueError TrueErrorOnFreshPoses(sim::Simulation* simulation, hal::Robot* robot,
                                hal::JointGroup* arm, const Babbler& babbler, FeatureModel* model,
                                int num_poses) {
  sim::World& world = simulation->world();
  sim::GroundTruth truth = world.MakeGroundTruth();
  hal::JointState state;
  state.Resize(arm->num_joints());
  std::mt19937_64 rng(20261224);
  std::array<double, kFeaturesPerMarker> sum2{};
  std::array<int, kFeaturesPerMarker> count{};
  TrueError result;
  for (int pose = 0; pose < num_poses; ++pose) {
    std::array<double, 7> target{};
    for (int j = 0; j < kNumModelJoints; ++j) {
      target[Sz(j)] = std::uniform_real_distribution<double>(babbler.box_min()(j),
                                                             babbler.box_max()(j))(rng);
    }
    target[6] = babbler.wrist_yaw();
    arm->WritePositions(target);
    // Until every joint is still (as the babbler waits before a capture), at most 3 s.
    for (int t = 0, still = 0; t < 3000 && still < 100; ++t) {
      robot->Step(1'000'000);
      arm->Read(&state);
      double fastest = 0.0;
      for (double v : state.velocity) fastest = std::max(fastest, std::abs(v));
      still = t > 50 && fastest < 0.2 * kDeg ? still + 1 : 0;
    }
    arm->Read(&state);
    JointVector q;
    for (int j = 0; j < kNumModelJoints; ++j) q(j) = state.position[Sz(j)];
    FeatureVector predicted;
    model->Predict(q, &predicted, nullptr);
    world.ComputeGroundTruth(&truth);
    for (int m = 0; m < kNumMarkers; ++m) {
      for (int e = 0; e < 2; ++e) {
        const sim::MarkerTruth& marker = truth.markers[Sz(m)];
        if (!marker.visible(e == 0 ? hal::Eye::kLeft : hal::Eye::kRight)) continue;
        const double du = predicted(FeatureIndex(m, 2 * e)) - marker.uv[Sz(e)].x();
        const double dv = predicted(FeatureIndex(m, 2 * e + 1)) - marker.uv[Sz(e)].y();
        sum2[Sz(2 * e)] += du * du;
        sum2[Sz(2 * e + 1)] += dv * dv;
        ++count[Sz(2 * e)];
        ++count[Sz(2 * e + 1)];
        result.max_px = std::max({result.max_px, std::abs(du), std::abs(dv)});
        ++result.samples;
      }
    }
  }
  for (std::size_t f = 0; f < sum2.size(); ++f) {
    result.rmse_px[f] = count[f] > 0 ? std::sqrt(sum2[f] / count[f]) : std::nan("");
  }
  return result;
}

TEST_F(TempDir, SimulatorBabblingLearnsASubPixelModel) {
  const int num_poses = SimPoses();
  const auto t0 = std::chrono::steady_clock::now();
  sim::Scenario scenario;  // the default scenario: 320 × 240 eyes, the table, the ball, 5 markers
  scenario.name = "default";
  sim::SimulationOptions sopt;
  sopt.render = false;  // frames are rendered on demand below, when the babbler captures
  auto simulation = std::make_shared<sim::Simulation>(scenario, sopt);
  auto robot = sim::MakeSimRobot(simulation);
  sim::Renderer renderer(simulation->scene());
  hal::JointGroup* arm = robot->joint_group(hal::kRightArm);
  hal::JointGroup* head = robot->joint_group(hal::kHead);
  ASSERT_NE(arm, nullptr);
  ASSERT_NE(head, nullptr);
  for (hal::JointGroup* g : {arm, head}) {
    ASSERT_EQ(g->Enable(), hal::Status::kOk);
    ASSERT_EQ(g->SetControlMode(hal::ControlMode::kPosition), hal::Status::kOk);
  }
  hal::JointState arm_state, head_state;
  arm_state.Resize(arm->num_joints());
  head_state.Resize(head->num_joints());
  head->Read(&head_state);
  ASSERT_EQ(head->WritePositions(head_state.position), hal::Status::kOk);  // hold the head

  BabblingConfig bc;
  bc.num_poses = num_poses;
  std::vector<hal::JointLimits> limits(arm->limits().begin(), arm->limits().end());
  auto babbler = std::make_unique<Babbler>(bc, limits);

  // Vision: the ball and the five markers, colours learnt from rendered views.
  vision::ColorDatabase colours;
  const std::vector<std::string> names =
      LearnSceneColours(simulation.get(), robot.get(), &renderer, arm, *babbler, &colours);
  vision::PipelineConfig pc;
  for (const std::string& n : names) pc.objects.push_back({.color = n});
  vision::Pipeline pipeline(colours, pc);
  bc.marker_objects.clear();
  for (int m = 0; m < static_cast<int>(scenario.robot.markers.size()); ++m) {
    bc.marker_objects.push_back(static_cast<int>(names.size() - scenario.robot.markers.size()) + m);
  }
  babbler = std::make_unique<Babbler>(bc, limits);

  DatasetHeader header;
  header.robot = scenario.name;
  for (int j = 0; j < 6; ++j) header.joint_names.push_back(arm->joint_names()[Sz(j)]);
  header.held_joint = {arm->joint_names()[6], babbler->wrist_yaw()};
  for (int i = 0; i < 6; ++i) header.head_rad[Sz(i)] = head_state.position[Sz(i)];
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  header.cameras = {DatasetCamera::FromIntrinsics(k), DatasetCamera::FromIntrinsics(k)};
  for (const auto& m : scenario.robot.markers) header.markers.push_back({m.name, m.position});
  const fs::path file = dir_ / "babble.dat";
  DatasetWriter writer(file, header);

  // The lock-step loop: 1 ms cycles; a stereo pair is rendered at most every 1/30 s while the
  // babbler waits for one (a camera that only the capture phase looks at).
  const std::int64_t period_ns = 1'000'000;
  const std::int64_t frame_period_ns = 33'333'333;
  std::int64_t last_frame_ns = -frame_period_ns;
  sim::ScenePose pose;
  hal::StereoFrame frame;
  vision::StereoDetections detections{};
  bool have_detections = false;
  std::vector<Capture> batch;
  double worst_setpoint_margin = 1e9, worst_measured_margin = 1e9;
  babbler->Start(writer.next_pose());
  ArmCommand cmd;
  std::int64_t frames_rendered = 0;
  while (!babbler->done()) {
    ASSERT_TRUE(simulation->healthy()) << simulation->failure();
    const std::int64_t now = robot->now_ns();
    arm->Read(&arm_state);
    head->Read(&head_state);
    for (int j = 0; j < 7; ++j) {
      const auto& l = limits[Sz(j)];
      worst_measured_margin = std::min({worst_measured_margin, arm_state.position[Sz(j)] - l.min_position,
                                        l.max_position - arm_state.position[Sz(j)]});
    }
    if (babbler->phase() == BabblerPhase::kCapturing && now - last_frame_ns >= frame_period_ns) {
      simulation->world().CapturePose(&pose);
      renderer.RenderStereo(pose, &frame.left, &frame.right);
      frame.left_capture_ns = frame.right_capture_ns = now;
      ++frame.sequence;
      pipeline.Detect(frame, nullptr, &detections);
      detections.eyes[0].capture_ns = detections.eyes[1].capture_ns = now;
      detections.sequence = frame.sequence;
      have_detections = true;
      last_frame_ns = now;
      ++frames_rendered;
    }
    BabblerInput in{now, arm_state.position, arm_state.velocity, head_state.position,
                    have_detections ? &detections : nullptr, {}};
    babbler->Cycle(in, &cmd);
    if (cmd.new_target) {
      for (int j = 0; j < 7; ++j) {
        const auto& l = limits[Sz(j)];
        worst_setpoint_margin = std::min({worst_setpoint_margin, cmd.position[Sz(j)] - l.min_position,
                                          l.max_position - cmd.position[Sz(j)]});
      }
    }
    ASSERT_EQ(ApplyArmCommand(cmd, arm), hal::Status::kOk);
    robot->Step(period_ns);
    // The writer's side (a thread of its own in the daemon): drain and append.
    Capture c;
    while (babbler->TryPopCapture(&c)) batch.push_back(c);
    if (batch.size() >= 50) {
      writer.Append(batch);
      batch.clear();
    }
  }
  writer.Append(batch);
  const double babble_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const BabblerStats stats = babbler->stats();
  EXPECT_GE(worst_setpoint_margin, bc.limit_margin_deg * kDeg - 1e-9);
  EXPECT_GE(worst_measured_margin, 0.0);
  EXPECT_EQ(stats.poses_visited, num_poses);
  EXPECT_LT(stats.timeouts, num_poses / 20);

  // The file on disk is what was captured.
  const BabblingDataset data = LoadBabblingDataset(file);
  EXPECT_EQ(data.observations().size(), writer.dataset().observations().size());
  EXPECT_GT(data.num_poses(), num_poses * 8 / 10) << "too few poses had a marker in view";
  const CoverageSummary coverage = SummarizeCoverage(data, std::vector<double>(babbler->box_min().data(), babbler->box_min().data() + 6),
                                                     std::vector<double>(babbler->box_max().data(), babbler->box_max().data() + 6));
  for (const auto& j : coverage.joints) EXPECT_GT(j.span_fraction, 0.9) << j.name;
  for (const auto& e : coverage.eyes) EXPECT_GT(e.cell_fraction, 0.2);

  const auto t1 = std::chrono::steady_clock::now();
  TrainForwardOptions topt;
  const ForwardModelBundle bundle = TrainForwardModel(data, topt);
  const double train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  std::cout << fmt::format("{} poses ({} frames rendered) babbled in {:.1f} s, trained in {:.1f} s\n",
                           num_poses, frames_rendered, babble_s, train_s)
            << coverage.ToText() << bundle.report.ToText();
  const double floor_px = num_poses >= 1000 ? 1.0 : 2.0;  // the floor, at ≤ 2000 poses
  for (const OutputReport& o : bundle.report.outputs) {
    EXPECT_GT(o.check_samples, 200) << o.name;
    EXPECT_LT(o.check_rmse_px, floor_px) << o.name;
  }
  // And the saved bundle predicts the held-out data as the report says.
  SaveForwardModel(dir_ / "model.json", bundle);
  auto model = ForwardModel::Load(dir_ / "model.json");
  EXPECT_EQ(model->bundle().report.outputs[2].check_rmse_px, bundle.report.outputs[2].check_rmse_px);

  // The claim itself, not the trainer's figure: the loaded model against the simulator's truth.
  const int fresh_poses = 100;
  const TrueError truth = TrueErrorOnFreshPoses(simulation.get(), robot.get(), arm, *babbler,
                                                model.get(), fresh_poses);
  std::cout << fmt::format(
      "true error on {} fresh poses ({} marker views): RMSE u_L {:.2f} v_L {:.2f} u_R {:.2f} "
      "v_R {:.2f} px, largest {:.2f} px\n",
      fresh_poses, truth.samples, truth.rmse_px[0], truth.rmse_px[1], truth.rmse_px[2],
      truth.rmse_px[3], truth.max_px);
  EXPECT_GT(truth.samples, fresh_poses * 2 * 3) << "fewer than three markers per eye and pose seen";
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    EXPECT_LT(truth.rmse_px[Sz(f)], floor_px) << bundle.report.outputs[Sz(f)].name;
  }
}

}  // namespace
}  // namespace cubreach::control
