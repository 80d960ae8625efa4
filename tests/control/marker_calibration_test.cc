// control::EstimateHandMarkers on datasets made from known markers: the exact kinematics
// project markers the dataset's header does not carry (it says they are all at the hand's
// origin), with pixel noise, blobs that were not the marker, and the head moving.

#include "control/gaze/marker_calibration.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "control/gaze/stereo_rig.h"
#include "kinematics/camera.h"
#include "kinematics/frames.h"

namespace cubreach::control {
namespace {

namespace kin = cubreach::kinematics;

struct Made {
  BabblingDataset dataset;
  std::array<Eigen::Vector3d, 3> truth;
  int outliers{0};
  std::array<int, 3> poses{};         // that saw each marker, in one eye or both
  std::array<int, 3> stereo_poses{};  // in both
};

// Poses around the demo's babbling box; the head moving by up to ±4° about the demo's view
// when `head_moves`.
Made MakeDataset(bool head_moves, double noise_px, double outlier_fraction, unsigned seed) {
  Made made;
  made.truth = {Eigen::Vector3d(-0.010, 0.000, -0.047), Eigen::Vector3d(0.080, 0.004, -0.042),
                Eigen::Vector3d(0.020, 0.034, -0.042)};
  DatasetHeader header;
  header.robot = "test";
  header.joint_names = {"q0", "q1", "q2", "q3", "q4", "q5"};
  header.held_joint.position_rad = 0.0873;
  header.head_rad = {-0.5585, 0.0, -0.2793, -0.4363, 0.0, 0.1920};
  header.markers = {{"back", {0, 0, 0}}, {"fingertips", {0, 0, 0}}, {"little_side", {0, 0, 0}}};
  header.SetHeadMoves(head_moves);
  made.dataset = BabblingDataset(header);
  const kin::IcubKinematics kinematics;
  const hal::CameraIntrinsics k = header.cameras.front().ToIntrinsics();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), chance(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  const std::array<double, 6> centre{-0.40, 0.60, 0.70, 1.40, -0.40, -0.60};  // [rad]
  int pose = 0;
  while (pose < 300) {
    Observation base;
    base.pose = pose;
    for (int i = 0; i < kNumModelJoints; ++i) {
      base.q(i) = centre[static_cast<std::size_t>(i)] + 0.2 * unit(rng);
    }
    base.head = header.head_rad;
    if (head_moves) {
      for (double& h : base.head) h += 0.07 * unit(rng);
    }
    kin::ArmAngles arm{};
    for (int i = 0; i < kNumModelJoints; ++i) arm[static_cast<std::size_t>(i)] = base.q(i);
    arm[kNumModelJoints] = header.held_joint.position_rad;
    const Eigen::Isometry3d X_RootHand =
        kinematics.X_RootHand(kin::Side::kRight, header.torso_rad, arm);
    const StereoRig rig = StereoRig::FromHead(kinematics, header.torso_rad, base.head, k);
    bool any = false;
    for (int m = 0; m < 3; ++m) {
      Observation o = base;
      o.marker = m;
      for (int eye = 0; eye < 2; ++eye) {
        Eigen::Vector2d uv;
        if (!rig.Project(X_RootHand * made.truth[static_cast<std::size_t>(m)], eye, &uv) ||
            !kin::InImage(k, uv) || chance(rng) < 0.1) {  // a tenth hidden from one eye
          continue;
        }
        uv += Eigen::Vector2d(noise(rng), noise(rng));
        if (chance(rng) < outlier_fraction) {  // another blob of the colour
          uv += Eigen::Vector2d(25.0 + 10.0 * unit(rng), 25.0 * unit(rng));
          ++made.outliers;
        }
        o.seen[static_cast<std::size_t>(eye)] = true;
        o.s[static_cast<std::size_t>(2 * eye)] = uv.x();
        o.s[static_cast<std::size_t>(2 * eye + 1)] = uv.y();
      }
      if (!o.seen[0] && !o.seen[1]) continue;
      made.dataset.Add(o);
      ++made.poses[static_cast<std::size_t>(m)];
      made.stereo_poses[static_cast<std::size_t>(m)] += o.seen[0] && o.seen[1] ? 1 : 0;
      any = true;
    }
    if (any) ++pose;
  }
  return made;
}

TEST(MarkerCalibration, MeasuresMarkersTheDatasetDoesNotKnow) {
  const Made made = MakeDataset(/*head_moves=*/false, 0.3, 0.0, 1);
  const std::vector<MarkerEstimate> e = EstimateHandMarkers(made.dataset, kin::IcubKinematics{});
  ASSERT_EQ(e.size(), 3u);
  for (std::size_t m = 0; m < 3; ++m) {
    SCOPED_TRACE(e[m].name);
    ASSERT_TRUE(e[m].valid);
    EXPECT_LT((e[m].p_Hand - made.truth[m]).norm(), 0.5e-3) << e[m].p_Hand.transpose();
    EXPECT_NEAR(e[m].rms_px, 0.3, 0.05);  // the noise, as nothing else is wrong
    EXPECT_EQ(e[m].poses, made.poses[m]);
    EXPECT_EQ(e[m].stereo_poses, made.stereo_poses[m]);
    EXPECT_LT(e[m].stereo_poses, 0.9 * e[m].poses);  // a tenth of the views hidden from one eye
    EXPECT_EQ(e[m].outliers, 0);
  }
}

TEST(MarkerCalibration, LeavesOutBlobsThatWereNotTheMarkerAndFollowsTheHead) {
  const Made made = MakeDataset(/*head_moves=*/true, 0.3, 0.05, 2);
  ASSERT_GT(made.outliers, 50);
  const std::vector<MarkerEstimate> e = EstimateHandMarkers(made.dataset, kin::IcubKinematics{});
  int outliers = 0;
  for (std::size_t m = 0; m < 3; ++m) {
    SCOPED_TRACE(e[m].name);
    ASSERT_TRUE(e[m].valid);
    EXPECT_LT((e[m].p_Hand - made.truth[m]).norm(), 0.5e-3) << e[m].p_Hand.transpose();
    EXPECT_LT(e[m].rms_px, 0.4);
    outliers += e[m].outliers;
  }
  EXPECT_EQ(outliers, made.outliers);  // each ≥ 15 px off, beyond the 3 px bound; no good one

  // With the head's motion ignored (every pose put at the reference view) the estimate is
  // worse: the head posture is what places the eyes.
  BabblingDataset held(made.dataset.header());
  for (Observation o : made.dataset.observations()) {
    o.head = made.dataset.header().head_rad;
    held.Add(o);
  }
  const std::vector<MarkerEstimate> wrong = EstimateHandMarkers(held, kin::IcubKinematics{});
  for (std::size_t m = 0; m < 3; ++m) EXPECT_GT(wrong[m].rms_px, 3.0 * e[m].rms_px);
}

TEST(MarkerCalibration, AMarkerNeverSeenByBothEyesIsNotMeasured) {
  Made made = MakeDataset(false, 0.3, 0.0, 3);
  BabblingDataset one_eye(made.dataset.header());
  for (Observation o : made.dataset.observations()) {
    if (o.marker == 1) o.seen[1] = false;  // the fingertips only ever in the left eye
    if (o.seen[0] || o.seen[1]) one_eye.Add(o);
  }
  const std::vector<MarkerEstimate> e = EstimateHandMarkers(one_eye, kin::IcubKinematics{});
  EXPECT_TRUE(e[0].valid);
  EXPECT_FALSE(e[1].valid);
  EXPECT_EQ(e[1].stereo_poses, 0);
  EXPECT_GT(e[1].poses, 0);
  EXPECT_TRUE(e[2].valid);
}

}  // namespace
}  // namespace cubreach::control
