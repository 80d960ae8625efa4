#include "sim/renderer.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "kinematics/camera.h"
#include "kinematics/frames.h"
#include "sim/world.h"
#include "tests/support/build_paths.h"

namespace cubreach::sim {
namespace {

namespace fs = std::filesystem;

/// The detection the issue asks for: threshold the ball's red, take the centroid.
struct Blob {
  double u{0}, v{0};
  int area{0};
  bool touches_border{false};
};
Blob RedCentroid(const cv::Mat& bgr) {
  Blob b;
  double su = 0, sv = 0;
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      const int blue = p[0], green = p[1], red = p[2];
      if (red > 60 && red > 3 * green && red > 3 * blue) {
        su += x;
        sv += y;
        ++b.area;
        if (x == 0 || y == 0 || x == bgr.cols - 1 || y == bgr.rows - 1) b.touches_border = true;
      }
    }
  }
  if (b.area > 0) {
    b.u = su / b.area;
    b.v = sv / b.area;
  }
  return b;
}

/// Pixels that differ between two images, and their centroid.
Blob DifferenceCentroid(const cv::Mat& a, const cv::Mat& b) {
  Blob blob;
  double su = 0, sv = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const cv::Vec3b p = a.at<cv::Vec3b>(y, x), q = b.at<cv::Vec3b>(y, x);
      const int d = std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]) + std::abs(p[2] - q[2]);
      if (d > 30) {
        su += x;
        sv += y;
        ++blob.area;
      }
    }
  }
  if (blob.area > 0) {
    blob.u = su / blob.area;
    blob.v = sv / blob.area;
  }
  return blob;
}

class RenderedBall : public ::testing::TestWithParam<std::pair<int, int>> {};

// A rendered ball's detected centre (threshold + centroid) matches the ground-truth projection
// of its centre within 1 px, and the exact outline's centre (the silhouette's centroid, which
// perspective shifts away from the centre's projection off axis) within 0.25 px.
TEST_P(RenderedBall, CentroidMatchesTheGroundTruthProjection) {
  Scenario s;
  s.cameras.width = GetParam().first;
  s.cameras.height = GetParam().second;
  s.cameras.msaa_samples = 4;
  s.ball.fixed = true;
  World world(s);
  Renderer renderer(world.scene());
  const double scale = s.cameras.width / 320.0;
  const std::vector<Eigen::Vector3d> positions = {
      {0.25, -0.10, 0.59}, {0.32, -0.05, 0.59}, {0.20, -0.16, 0.59}, {0.30, -0.14, 0.63},
      {0.24, -0.03, 0.62}, {0.35, -0.12, 0.59}, {0.30, -0.02, 0.66}, {0.22, -0.08, 0.70}};
  ScenePose pose;
  GroundTruth truth = world.MakeGroundTruth();
  int checked = 0;
  for (const Eigen::Vector3d& p : positions) {
    ASSERT_TRUE(world.SetBallPosition(p)) << "cannot put the ball at " << p.transpose();
    world.CapturePose(&pose);
    world.ComputeGroundTruth(&truth);
    cv::Mat left, right;
    renderer.RenderStereo(pose, &left, &right);
    ASSERT_EQ(left.cols, s.cameras.width);
    ASSERT_EQ(left.rows, s.cameras.height);
    for (int eye = 0; eye < 2; ++eye) {
      SCOPED_TRACE(::testing::Message() << "ball at " << p.transpose() << ", eye " << eye);
      const Blob blob = RedCentroid(eye == 0 ? left : right);
      ASSERT_TRUE(truth.ball.visible(static_cast<hal::Eye>(eye)));
      ASSERT_TRUE(truth.ball.outline_valid[static_cast<std::size_t>(eye)]);
      const auto& outline = truth.ball.outline[static_cast<std::size_t>(eye)];
      ASSERT_GT(blob.area, 100);
      ASSERT_FALSE(blob.touches_border);
      const Eigen::Vector2d c(blob.u, blob.v);
      EXPECT_LT((c - outline.centre).norm(), 0.25 * scale);
      EXPECT_NEAR(blob.area, M_PI * outline.semi_major * outline.semi_minor,
                  0.03 * blob.area + 3.0 * scale);
      const Eigen::Vector2d& uv = truth.ball.uv[static_cast<std::size_t>(eye)];
      // Perspective moves the silhouette's centroid off the centre's projection by about
      // f·tanθ·sin²α (θ off the axis, α the ball's angular radius): a fraction of a pixel near
      // the axis, a few pixels at the image's edge. Where the truth says it is small, the
      // detected centre is within 1 px of the projected centre.
      if ((outline.centre - uv).norm() < 0.7) {
        EXPECT_LT((c - uv).norm(), 1.0) << "centre projection " << uv.transpose();
        ++checked;
      }
    }
  }
  EXPECT_GE(checked, 2);
}

INSTANTIATE_TEST_SUITE_P(Sizes, RenderedBall,
                         ::testing::Values(std::pair{320, 240}, std::pair{640, 480}));

// The grey level of `image` at the projection of a point of the calibration board.
double GreyAtBoardPoint(const World& world, const ScenePose& pose, const cv::Mat& image, int eye,
                        const Eigen::Vector3d& p_Board) {
  const Eigen::Vector3d p_Camera = pose.X_WorldCamera[static_cast<std::size_t>(eye)].inverse() *
                                   world.X_WorldCalibrationBoard() * p_Board;
  Eigen::Vector2d uv;
  if (!kinematics::Project(world.scene().eye_intrinsics, p_Camera, &uv)) return -1.0;
  const cv::Vec3b bgr = image.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())),
                                            static_cast<int>(std::lround(uv.x())));
  return (bgr[0] + bgr[1] + bgr[2]) / 3.0;
}

// A ball scenario: the ball where the truth says. The calibration scenario (no ball): the
// board's black and white squares where its pose says.
TEST(Renderer, EveryShippedScenarioRendersTheBallOrTheBoardWhereTheTruthSaysInBothEyes) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(CUBREACH_SOURCE_DIR) / "config/scenarios")) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  ASSERT_GE(files.size(), 7u);
  for (const fs::path& file : files) {
    SCOPED_TRACE(file.string());
    const Scenario s = LoadScenario(file);
    World world(s);
    Renderer renderer(world.scene());
    ScenePose pose;
    world.CapturePose(&pose);
    GroundTruth truth = world.MakeGroundTruth();
    world.ComputeGroundTruth(&truth);
    cv::Mat left, right, world_view;
    renderer.RenderStereo(pose, &left, &right);
    renderer.Render(pose, WorldView(world.scene()), &world_view);
    EXPECT_EQ(world_view.cols, s.world_camera.width);
    cv::Scalar mean, stddev;
    cv::meanStdDev(world_view, mean, stddev);
    EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 10.0);  // not a blank picture
    if (!s.ball.enabled) {
      ASSERT_TRUE(s.calibration_board.enabled);
      // Beside the board's centre: square (nx+1)/2 is black (i + j even), the one before it
      // white (sim/environment.cc).
      const double half = 0.5 * s.calibration_board.square_m;
      for (int eye = 0; eye < 2; ++eye) {
        const cv::Mat& image = eye == 0 ? left : right;
        const double black = GreyAtBoardPoint(world, pose, image, eye, {half, 0.0, 0.0});
        const double white = GreyAtBoardPoint(world, pose, image, eye, {-half, 0.0, 0.0});
        EXPECT_GE(black, 0.0) << "eye " << eye;
        EXPECT_GT(white - black, 100.0)
            << "eye " << eye << ": white " << white << ", black " << black;
      }
      continue;
    }
    // Take the ball away: what changes is the ball.
    ASSERT_TRUE(world.SetBallPosition({-3.0, 3.0, 0.5}));
    world.CapturePose(&pose);
    cv::Mat left0, right0;
    renderer.RenderStereo(pose, &left0, &right0);
    for (int eye = 0; eye < 2; ++eye) {
      const Blob ball = DifferenceCentroid(eye == 0 ? left : right, eye == 0 ? left0 : right0);
      EXPECT_GT(ball.area, 150) << "eye " << eye;
      const Eigen::Vector2d& centre = truth.ball.outline[static_cast<std::size_t>(eye)].centre;
      EXPECT_LT((Eigen::Vector2d(ball.u, ball.v) - centre).norm(), 3.0 * s.cameras.width / 320.0)
          << "eye " << eye;
    }
  }
}

// The markers of `side`'s hand, rendered, have their colour where the truth projects them;
// returns how many (marker, eye) pairs were visible.
int MarkersSeenWhereTheTruthProjectsThem(const World& world, kinematics::Side side) {
  Renderer renderer(world.scene());
  ScenePose pose;
  world.CapturePose(&pose);
  GroundTruth truth = world.MakeGroundTruth();
  world.ComputeGroundTruth(&truth);
  cv::Mat left, right;
  renderer.RenderStereo(pose, &left, &right);
  const std::vector<MarkerTruth>& markers = truth.hand_markers(side);
  EXPECT_EQ(markers.size(), world.scenario().robot.markers.size());
  int seen = 0;
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const MarkerTruth& m = markers[i];
    for (int eye = 0; eye < 2; ++eye) {
      if (!m.visible(static_cast<hal::Eye>(eye))) continue;
      const cv::Mat& img = eye == 0 ? left : right;
      const Eigen::Vector2d uv = m.uv[static_cast<std::size_t>(eye)];
      const cv::Vec3b p = img.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())),
                                            static_cast<int>(std::lround(uv.x())));
      const Colour& c = world.scenario().robot.markers[i].colour;
      // The pixel at the projection has the marker's hue: its strongest channel is the colour's.
      const double rgb[3] = {c.r, c.g, c.b};
      const int bgr[3] = {p[2], p[1], p[0]};
      for (int ch = 0; ch < 3; ++ch) {
        if (rgb[ch] < 0.3) {
          for (int other = 0; other < 3; ++other) {
            if (rgb[other] > 0.7) {
              EXPECT_GT(bgr[other], bgr[ch] + 40) << m.name << " eye " << eye;
            }
          }
        }
      }
      ++seen;
    }
  }
  return seen;
}

TEST(Renderer, MarkersAppearWhereTheTruthProjectsThem) {
  const World world(Scenario{});
  EXPECT_GE(MarkersSeenWhereTheTruthProjectsThem(world, kinematics::Side::kRight), 4);
}

// The left hand carries the right hand's markers mirrored: with the left arm at the right
// arm's default posture and the head mirrored, each left marker is the mirror image (world
// y → −y) of where the kinematics put the right one, and it is rendered there.
TEST(Renderer, TheLeftHandsMarkersAreTheRightHandsMirrored) {
  Scenario scenario;
  scenario.robot.left_arm = true;
  scenario.robot.left_arm_deg = scenario.robot.right_arm_deg;
  scenario.robot.right_arm_deg = {0.0, 40.0, 0.0, 15.0, 0.0, 0.0, 0.0};  // hanging aside
  std::array<double, 6> head{};
  for (std::size_t j = 0; j < 6; ++j) head[j] = scenario.robot.head_deg[j] * M_PI / 180.0;
  head = kinematics::MirroredHead(head);
  for (std::size_t j = 0; j < 6; ++j) scenario.robot.head_deg[j] = head[j] * 180.0 / M_PI;
  const World world(scenario);
  GroundTruth truth = world.MakeGroundTruth();
  world.ComputeGroundTruth(&truth);
  ASSERT_EQ(truth.left_markers.size(), scenario.robot.markers.size());

  const kinematics::IcubKinematics kin;
  std::array<double, 7> arm{};
  for (std::size_t j = 0; j < 7; ++j) arm[j] = scenario.robot.left_arm_deg[j] * M_PI / 180.0;
  const Eigen::Isometry3d X_WorldRightHand =
      kin.X_WorldHand(kinematics::Side::kRight, std::array<double, 3>{}, arm);
  for (std::size_t i = 0; i < truth.left_markers.size(); ++i) {
    const auto& p = scenario.robot.markers[i].position;
    Eigen::Vector3d mirrored = X_WorldRightHand * Eigen::Vector3d(p[0], p[1], p[2]);
    mirrored.y() = -mirrored.y();
    EXPECT_LT((truth.left_markers[i].p_World - mirrored).norm(), 2e-3)
        << truth.left_markers[i].name;
  }
  EXPECT_GE(MarkersSeenWhereTheTruthProjectsThem(world, kinematics::Side::kLeft), 4);
}

TEST(Renderer, WorldViewLooksAtItsTarget) {
  const CameraView v = LookAtView({1, 0, 1}, {0, 0, 1}, 640, 480, 45.0);
  EXPECT_LT((v.X_WorldCamera.linear().col(2) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-12);
  EXPECT_LT((v.X_WorldCamera.linear().col(1) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);  // down
  EXPECT_NEAR(v.intrinsics.fy, 240.0 / std::tan(22.5 * M_PI / 180.0), 1e-9);
}

}  // namespace
}  // namespace cubreach::sim
