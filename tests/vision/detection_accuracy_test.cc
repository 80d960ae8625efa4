// Ball detection accuracy on synthetic 320 × 240 images: a shaded ball (Lambertian, light 35°
// off the view axis from the upper left, ambient 30 %), anti-aliased by 8 × 8 supersampling,
// blurred (σ = 0.8 px), with Gaussian noise (σ = 2 grey levels), over clutter of other
// colours, with same-coloured distractor balls smaller than the ball. The colour is learned
// from another rendered image with its ground-truth mask, as the demo learns its colours.
// Radii 10–40 px; the ball whole, cut by the image border, or partly hidden by an occluder.
// The five hand markers (radius 3–6 px) are found in the same pass.

#include <algorithm>
#include <cmath>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "vision/pipeline.h"
#include "vision/testing/synthetic_scene.h"

namespace cubreach::vision {
namespace {

using testing::Ball;
using testing::HsvToBgr;
using testing::Occluder;
using testing::RenderScene;
using testing::SceneOptions;

constexpr double kBallHue = 2.0;  // red: the hue wraps around 0
constexpr double kMarkerHues[5] = {30.0, 60.0, 90.0, 120.0, 150.0};
const cv::Vec3d kAlbedo = HsvToBgr(kBallHue, 0.85, 0.9);

SceneOptions Options(std::uint64_t seed) {
  SceneOptions o;
  o.seed = seed;
  o.avoid_hues = {kBallHue};
  for (double h : kMarkerHues) o.avoid_hues.push_back(h);
  o.hue_gap = 14.0;
  return o;
}

struct Setup {
  ColorDatabase db;
  PipelineConfig config;
};

const Setup& Learned() {
  static const Setup setup = [] {
    Setup s;
    const Ball ball{150.0, 110.0, 30.0, kAlbedo};
    const auto scene = RenderScene(Options(99), std::span<const Ball>(&ball, 1));
    s.db.Put(LearnColor(scene.bgr, scene.visible_masks[0], "ball"));
    ObjectConfig o;
    o.color = "ball";
    s.config.objects.push_back(o);
    for (int i = 0; i < 5; ++i) {
      const Ball m{160.0, 120.0, 12.0, HsvToBgr(kMarkerHues[i], 0.85, 0.9)};
      const auto ms = RenderScene(Options(200 + static_cast<std::uint64_t>(i)), std::span<const Ball>(&m, 1));
      const std::string name = fmt::format("marker{}", i);
      s.db.Put(LearnColor(ms.bgr, ms.visible_masks[0], name));
      ObjectConfig mo;
      mo.color = name;
      mo.open_size = 1;  // markers are a few pixels across: an opening would square them
      s.config.objects.push_back(mo);
    }
    return s;
  }();
  return setup;
}

enum class Case { kWhole, kBorder, kHidden };

struct Trial {
  Ball ball;
  std::vector<Ball> scene_balls;
  std::vector<Occluder> occluders;
};

// A ball of radius 10–40 px with distractors (same colour, radius ≤ half the ball's, apart
// from it) and, for kBorder, its centre 0.3–0.6 radii inside the left or right border (12 to
// 31 % of it outside), for kHidden an occluder cutting off a cap of 5–17 % of its area.
Trial MakeTrial(Case c, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Trial t;
  const double r = 10.0 + 30.0 * u(*rng);
  t.ball = {r + 5 + (320 - 2 * r - 10) * u(*rng), r + 5 + (240 - 2 * r - 10) * u(*rng), r, kAlbedo};
  if (c == Case::kBorder) {
    const double inside = (0.3 + 0.3 * u(*rng)) * r;
    t.ball.cx = u(*rng) < 0.5 ? inside : 319.0 - inside;
  }
  t.scene_balls.push_back(t.ball);
  for (int k = 0; k < 6; ++k) {
    const double rr = (0.15 + 0.35 * u(*rng)) * r;
    const Ball d{rr + (320 - 2 * rr) * u(*rng), rr + (240 - 2 * rr) * u(*rng), rr, kAlbedo};
    if (std::hypot(d.cx - t.ball.cx, d.cy - t.ball.cy) < r + rr + 4) continue;
    t.scene_balls.push_back(d);
  }
  if (c == Case::kHidden) {
    const double a = 2 * std::numbers::pi * u(*rng), dx = std::cos(a), dy = std::sin(a);
    const double offset = (0.55 + 0.25 * u(*rng)) * r;  // chord distance from the centre
    const cv::Point2d at(t.ball.cx + dx * offset, t.ball.cy + dy * offset), n(dx, dy), along(-dy, dx);
    t.occluders.push_back({{at + along * (2 * r), at + along * (2 * r) + n * (2 * r),
                            at - along * (2 * r) + n * (2 * r), at - along * (2 * r)},
                           {105.0, 125.0, 95.0}});
  }
  return t;
}

struct Stats {
  std::vector<double> errors;
  double Percentile(double p) const {
    std::vector<double> v = errors;
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * v.size())))];
  }
  double Max() const { return *std::max_element(errors.begin(), errors.end()); }
};

Stats RunTrials(Case c, int trials, std::uint64_t seed) {
  Pipeline pipeline(Learned().db, Learned().config);
  std::mt19937 rng(static_cast<unsigned>(seed));
  Stats stats;
  for (int k = 0; k < trials; ++k) {
    const Trial t = MakeTrial(c, &rng);
    const auto scene = RenderScene(Options(seed * 1000 + static_cast<std::uint64_t>(k)), t.scene_balls, t.occluders);
    EyeDetections d;
    pipeline.Detect(scene.bgr, &d);
    const Detection& ball = d.objects[0];
    EXPECT_TRUE(ball.found) << "trial " << k << ": " << ToString(ball.status);
    if (!ball.found) continue;
    const double error = std::hypot(ball.u_px - t.ball.cx, ball.v_px - t.ball.cy);
    stats.errors.push_back(error);
    EXPECT_NEAR(ball.semi_major_px, t.ball.radius, 1.0) << "trial " << k;
    if (c == Case::kBorder) {
      EXPECT_GT(ball.border_fraction, 0.1) << "trial " << k;
    } else {
      EXPECT_EQ(ball.border_fraction, 0.0) << "trial " << k;
    }
  }
  return stats;
}

TEST(DetectionAccuracy, WholeBallCentreWithinAThirdOfAPixel) {
  const Stats s = RunTrials(Case::kWhole, 30, 1);
  ASSERT_EQ(s.errors.size(), 30u);
  EXPECT_LT(s.Max(), 0.3) << "median " << s.Percentile(0.5);
  EXPECT_LT(s.Percentile(0.5), 0.1);
}

// Cut by the image border or partly hidden, the visible outline is an arc of 210°–320° of
// the ball plus straight edges (the border's cracks are left out; an occluder's edge is
// rejected by the sector-consensus fit). Clutter edges within a pixel or two of a partial
// outline move the worst trials above 0.3 px; 90 % stay below it.
TEST(DetectionAccuracy, BallCutByTheImageBorder) {
  const Stats s = RunTrials(Case::kBorder, 30, 2);
  ASSERT_EQ(s.errors.size(), 30u);
  EXPECT_LT(s.Percentile(0.5), 0.15);
  EXPECT_LT(s.Percentile(0.9), 0.3);
  EXPECT_LT(s.Max(), 1.0);
}

TEST(DetectionAccuracy, BallPartlyHidden) {
  const Stats s = RunTrials(Case::kHidden, 30, 3);
  ASSERT_EQ(s.errors.size(), 30u);
  EXPECT_LT(s.Percentile(0.5), 0.15);
  EXPECT_LT(s.Percentile(0.9), 0.3);
  EXPECT_LT(s.Max(), 1.0);
}

TEST(DetectionAccuracy, BallAndFiveMarkersInOnePass) {
  Pipeline pipeline(Learned().db, Learned().config);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int k = 0; k < 10; ++k) {
    std::vector<Ball> balls{{60 + 60 * u(rng), 120 + 40 * (u(rng) - 0.5), 15 + 10 * u(rng), kAlbedo}};
    for (int i = 0; i < 5; ++i) {  // a hand: five markers close together
      balls.push_back({200 + 15 * i + 4 * u(rng), 60 + 25 * i + 4 * u(rng), 3.0 + 3.0 * u(rng),
                       HsvToBgr(kMarkerHues[i], 0.85, 0.9)});
    }
    const auto scene = RenderScene(Options(4000 + static_cast<std::uint64_t>(k)), balls);
    EyeDetections d;
    pipeline.Detect(scene.bgr, &d);
    for (int i = 0; i < 6; ++i) {
      const Detection& det = d.objects[static_cast<std::size_t>(i)];
      ASSERT_TRUE(det.found) << "trial " << k << " object " << i << ": " << ToString(det.status)
                             << " (" << ToString(det.fit_status) << "), area " << det.area_px
                             << ", radius " << balls[static_cast<std::size_t>(i)].radius;
      const double e = std::hypot(det.u_px - balls[static_cast<std::size_t>(i)].cx,
                                  det.v_px - balls[static_cast<std::size_t>(i)].cy);
      worst = std::max(worst, e);
      EXPECT_LT(e, 0.35) << "trial " << k << " object " << i << " radius "
                         << balls[static_cast<std::size_t>(i)].radius;
    }
  }
  RecordProperty("worst_centre_error_px", fmt::format("{:.3f}", worst));
}

}  // namespace
}  // namespace cubreach::vision
