// The fast pipeline gives exactly what the plain OpenCV chain gives: the per-pixel class
// table against cvtColor + calcBackProject + threshold for every 24-bit colour, the cleaned
// masks against morphologyEx, the detections field by field; search windows; "not found" as
// a result; the plain result structs through a triple buffer.

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/config_schema.h"
#include "rt/triple_buffer.h"
#include "vision/pipeline.h"
#include "vision/testing/synthetic_scene.h"

namespace cubreach::vision {
namespace {

using testing::Ball;
using testing::HsvToBgr;
using testing::RenderScene;
using testing::SceneOptions;

// Hues of the ball and of five markers, OpenCV units (red wraps around 0).
constexpr double kHues[6] = {2.0, 30.0, 60.0, 90.0, 120.0, 150.0};
const char* const kNames[6] = {"ball", "yellow", "green", "cyan", "blue", "magenta"};

ColorDatabase SixColours() {
  ColorDatabase db;
  for (int i = 0; i < 6; ++i) {
    SceneOptions o;
    o.seed = 100 + static_cast<std::uint64_t>(i);
    o.avoid_hues.assign(std::begin(kHues), std::end(kHues));
    o.hue_gap = 12.0;
    const Ball b{160.0, 120.0, 28.0, HsvToBgr(kHues[i], 0.85, 0.9)};
    const auto scene = RenderScene(o, std::span<const Ball>(&b, 1));
    db.Put(LearnColor(scene.bgr, scene.visible_masks[0], kNames[i]));
  }
  return db;
}

const ColorDatabase& Db() {
  static const ColorDatabase db = SixColours();
  return db;
}

PipelineConfig SixObjects() {
  PipelineConfig c;
  const int open[6] = {3, 1, 3, 5, 7, 3};
  const double likelihood[6] = {0.02, 0.05, 0.0, 0.1, 0.02, 0.3};
  for (int i = 0; i < 6; ++i) {
    ObjectConfig o;
    o.color = kNames[i];
    o.open_size = open[i];
    o.min_likelihood = likelihood[i];
    o.refine = i == 0;
    c.objects.push_back(o);
  }
  return c;
}

// A ball, five markers and same-coloured distractors on clutter.
testing::Scene SixObjectScene(int width, int height, std::uint64_t seed) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double s = width / 320.0;
  std::vector<Ball> balls;
  balls.push_back({width * (0.2 + 0.3 * u(rng)), height * (0.3 + 0.4 * u(rng)), s * (14 + 14 * u(rng)),
                   HsvToBgr(kHues[0], 0.85, 0.9)});
  for (int i = 1; i < 6; ++i) {
    // Radius 6–8 px, so that even the 7 × 7 opening leaves something to find.
    balls.push_back({width * (0.6 + 0.05 * i), height * (0.15 + 0.14 * i), s * (6 + 2 * u(rng)),
                     HsvToBgr(kHues[i], 0.85, 0.9)});
  }
  for (int k = 0; k < 4; ++k) {  // smaller distractors of random object colours
    balls.push_back({width * u(rng), height * u(rng), s * (2 + 3 * u(rng)),
                     HsvToBgr(kHues[static_cast<std::size_t>(k) % 6], 0.85, 0.9)});
  }
  SceneOptions o;
  o.width = width;
  o.height = height;
  o.seed = seed;
  o.avoid_hues.assign(std::begin(kHues), std::end(kHues));
  o.hue_gap = 12.0;
  return RenderScene(o, balls);
}

void ExpectSame(const Detection& a, const Detection& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.found, b.found);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.fit_status, b.fit_status);
  // Bit for bit: the same blob gives the same points in the same order to the same fit.
  EXPECT_EQ(a.u_px, b.u_px);
  EXPECT_EQ(a.v_px, b.v_px);
  EXPECT_EQ(a.semi_major_px, b.semi_major_px);
  EXPECT_EQ(a.semi_minor_px, b.semi_minor_px);
  EXPECT_EQ(a.angle_rad, b.angle_rad);
  EXPECT_EQ(a.area_px, b.area_px);
  EXPECT_EQ(a.centroid_u_px, b.centroid_u_px);
  EXPECT_EQ(a.centroid_v_px, b.centroid_v_px);
  EXPECT_EQ(a.bbox_x, b.bbox_x);
  EXPECT_EQ(a.bbox_y, b.bbox_y);
  EXPECT_EQ(a.bbox_width, b.bbox_width);
  EXPECT_EQ(a.bbox_height, b.bbox_height);
  EXPECT_EQ(a.boundary_points, b.boundary_points);
  EXPECT_EQ(a.fit_rms_px, b.fit_rms_px);
  EXPECT_EQ(a.border_fraction, b.border_fraction);
  EXPECT_EQ(a.inlier_fraction, b.inlier_fraction);
}

void ExpectFinite(const Detection& d) {
  for (double v : {d.u_px, d.v_px, d.semi_major_px, d.semi_minor_px, d.angle_rad, d.centroid_u_px,
                   d.centroid_v_px, d.fit_rms_px, d.border_fraction, d.inlier_fraction}) {
    EXPECT_TRUE(std::isfinite(v));
  }
}

TEST(Pipeline, ClassTableReproducesOpenCvForEveryColour) {
  const PipelineConfig config = SixObjects();
  const Pipeline p(Db(), config);
  EXPECT_GT(p.mixed_cell_fraction(), 0.0);
  EXPECT_LT(p.mixed_cell_fraction(), 0.5);
  // All 2^24 colours, 256 images of 256 × 256 (one per blue level).
  cv::Mat colours(256, 256, CV_8UC3), hsv, bp;
  std::vector<cv::Mat> expected(6);
  long mismatches = 0;
  for (int b = 0; b < 256; ++b) {
    for (int g = 0; g < 256; ++g) {
      cv::Vec3b* row = colours.ptr<cv::Vec3b>(g);
      for (int r = 0; r < 256; ++r) {
        row[r] = cv::Vec3b(static_cast<std::uint8_t>(b), static_cast<std::uint8_t>(g),
                           static_cast<std::uint8_t>(r));
      }
    }
    cv::cvtColor(colours, hsv, cv::COLOR_BGR2HSV);
    for (int i = 0; i < 6; ++i) {
      BackProject(hsv, Db().Get(kNames[i]), &bp);
      cv::threshold(bp, expected[static_cast<std::size_t>(i)], 255.0 * config.objects[static_cast<std::size_t>(i)].min_likelihood,
                    255, cv::THRESH_BINARY);
    }
    for (int g = 0; g < 256; ++g) {
      for (int r = 0; r < 256; ++r) {
        std::uint8_t want = 0;
        for (int i = 0; i < 6; ++i) {
          if (expected[static_cast<std::size_t>(i)].at<std::uint8_t>(g, r) != 0) want |= static_cast<std::uint8_t>(1u << i);
        }
        const std::uint8_t got =
            p.Classify(static_cast<std::uint8_t>(b), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(r));
        if (got != want && ++mismatches < 5) {
          ADD_FAILURE() << "colour (" << b << ", " << g << ", " << r << "): table "
                        << int{got} << ", OpenCV " << int{want};
        }
      }
    }
  }
  EXPECT_EQ(mismatches, 0);
}

TEST(Pipeline, MasksAndDetectionsEqualThePlainOpenCvChain) {
  const PipelineConfig config = SixObjects();
  Pipeline p(Db(), config);
  std::vector<ColorModel> models;
  for (const ObjectConfig& o : config.objects) models.push_back(Db().Get(o.color));
  for (auto [w, h, seed] : {std::tuple{320, 240, 1}, {320, 240, 2}, {640, 480, 3}, {317, 239, 4},
                            {33, 17, 5}}) {
    const auto scene = SixObjectScene(w, h, static_cast<std::uint64_t>(seed));
    EyeDetections fast, ref;
    std::vector<cv::Mat> masks;
    p.Detect(scene.bgr, &fast);
    DetectReference(scene.bgr, models, config, &ref, &masks);
    ASSERT_EQ(fast.num_objects, 6);
    for (int i = 0; i < 6; ++i) {
      const std::string what = fmt::format("{}×{} seed {} object {}", w, h, seed, kNames[i]);
      const cv::Mat mine = p.LastMask(i);
      EXPECT_EQ(cv::countNonZero(mine != masks[static_cast<std::size_t>(i)]), 0) << what;
      ExpectSame(fast.objects[static_cast<std::size_t>(i)], ref.objects[static_cast<std::size_t>(i)], what);
      ExpectFinite(fast.objects[static_cast<std::size_t>(i)]);
    }
    if (w >= 320) {
      for (int i = 0; i < 6; ++i) EXPECT_TRUE(fast.objects[static_cast<std::size_t>(i)].found) << kNames[i];
    }
  }
}

TEST(Pipeline, AcceptsImagesThatAreViewsIntoLargerOnes) {
  const PipelineConfig config = SixObjects();
  Pipeline p(Db(), config);
  const auto big = SixObjectScene(400, 300, 6);
  const cv::Mat view = big.bgr(cv::Rect(40, 30, 320, 240));  // not continuous
  ASSERT_FALSE(view.isContinuous());
  EyeDetections a, b;
  p.Detect(view, &a);
  p.Detect(view.clone(), &b);
  for (int i = 0; i < 6; ++i) ExpectSame(a.objects[static_cast<std::size_t>(i)], b.objects[static_cast<std::size_t>(i)], kNames[i]);
}

TEST(Pipeline, SearchWindowsGiveTheWholeImageResult) {
  const PipelineConfig config = SixObjects();
  Pipeline p(Db(), config);
  const auto scene = SixObjectScene(320, 240, 7);
  EyeDetections full;
  p.Detect(scene.bgr, &full);
  EyeWindows windows{};
  for (int i = 0; i < 6; ++i) {
    const Detection& d = full.objects[static_cast<std::size_t>(i)];
    ASSERT_TRUE(d.found) << kNames[i] << ": " << ToString(d.status) << " area " << d.area_px;
    // Generous windows, and windows smaller than the object (they grow until it fits).
    windows[static_cast<std::size_t>(i)] =
        SearchWindow::Around(d.u_px + 1.5, d.v_px - 1.0, i % 2 == 0 ? d.semi_major_px + 8 : 2.0);
  }
  EyeDetections win;
  p.Detect(scene.bgr, windows, &win);
  for (int i = 0; i < 6; ++i) {
    EXPECT_TRUE(win.objects[static_cast<std::size_t>(i)].window_used);
    ExpectSame(win.objects[static_cast<std::size_t>(i)], full.objects[static_cast<std::size_t>(i)], kNames[i]);
  }
  // A window off the image finds nothing; a disabled one searches everywhere.
  EyeWindows off{};
  off[0] = SearchWindow::Around(-500.0, -500.0, 20.0);
  p.Detect(scene.bgr, off, &win);
  EXPECT_FALSE(win.objects[0].found);
  EXPECT_EQ(win.objects[0].status, DetectionStatus::kNoPixels);
  EXPECT_TRUE(win.objects[0].window_used);
  ExpectSame(win.objects[1], full.objects[1], "disabled window");
  EXPECT_FALSE(SearchWindow::Around(std::nan(""), 3.0, 5.0).enabled);
}

TEST(Pipeline, NotFoundIsAResultWithFiniteFields) {
  const PipelineConfig config = SixObjects();
  Pipeline p(Db(), config);
  EyeDetections d;
  const cv::Mat grey(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  p.Detect(grey, &d);
  for (int i = 0; i < 6; ++i) {
    EXPECT_FALSE(d.objects[static_cast<std::size_t>(i)].found);
    EXPECT_EQ(d.objects[static_cast<std::size_t>(i)].status, DetectionStatus::kNoPixels);
    ExpectFinite(d.objects[static_cast<std::size_t>(i)]);
  }
  // A speck of the ball's colour smaller than min_area_px.
  cv::Mat speck = grey.clone();
  const cv::Vec3d c = HsvToBgr(kHues[0], 0.85, 0.9);
  speck(cv::Rect(100, 100, 2, 2)).setTo(cv::Scalar(c[0], c[1], c[2]));
  PipelineConfig no_open = config;
  no_open.objects[0].open_size = 1;
  Pipeline q(Db(), no_open);
  q.Detect(speck, &d);
  EXPECT_EQ(d.objects[0].status, DetectionStatus::kTooSmall);
  EXPECT_EQ(d.objects[0].area_px, 4);
  ExpectFinite(d.objects[0]);
  // Bad images.
  for (const cv::Mat& bad : {cv::Mat(), cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)),
                             cv::Mat(10, 10, CV_32FC3, cv::Scalar(0))}) {
    p.Detect(bad, &d);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(d.objects[static_cast<std::size_t>(i)].status, DetectionStatus::kBadImage);
  }
  EXPECT_EQ(d.objects[6].status, DetectionStatus::kNotSearched);
}

TEST(Pipeline, StereoFramesCarryTheirCaptureTimesThroughATripleBuffer) {
  const PipelineConfig config = SixObjects();
  Pipeline p(Db(), config);
  hal::StereoFrame frame;
  frame.left = SixObjectScene(320, 240, 8).bgr;
  frame.right = SixObjectScene(320, 240, 9).bgr;
  frame.left_capture_ns = 1'000'000;
  frame.right_capture_ns = 1'000'400;
  frame.sequence = 42;
  rt::TripleBuffer<StereoDetections> exchange;
  p.Detect(frame, nullptr, &exchange.write_buffer());
  exchange.Publish();
  ASSERT_TRUE(exchange.Update());
  const StereoDetections& got = exchange.read_buffer();
  EXPECT_EQ(got.sequence, 42u);
  EXPECT_EQ(got.eye(hal::Eye::kLeft).capture_ns, 1'000'000);
  EXPECT_EQ(got.eye(hal::Eye::kRight).capture_ns, 1'000'400);
  EXPECT_TRUE(got.eye(hal::Eye::kLeft).objects[0].found);
  EXPECT_TRUE(got.eye(hal::Eye::kRight).objects[0].found);
  EyeDetections left;
  p.Detect(frame.left, &left);
  ExpectSame(got.eye(hal::Eye::kLeft).objects[0], left.objects[0], "left ball");
}

TEST(Pipeline, BadConfigurationsAreRejected) {
  PipelineConfig c = SixObjects();
  c.objects[2].color = "purple";
  try {
    Pipeline p(Db(), c);
    FAIL();
  } catch (const UnknownColorError& e) {
    EXPECT_NE(std::string(e.what()).find("known colours: ball, yellow"), std::string::npos);
  }
  c = SixObjects();
  c.objects[1].open_size = 4;
  EXPECT_THROW(Pipeline(Db(), c), std::invalid_argument);
  c = SixObjects();
  c.objects[1].min_likelihood = 1.0;
  EXPECT_THROW(Pipeline(Db(), c), std::invalid_argument);
  c.objects.clear();
  EXPECT_THROW(Pipeline(Db(), c), std::invalid_argument);
  c = SixObjects();
  for (int i = 0; i < 3; ++i) c.objects.push_back(c.objects[0]);
  EXPECT_THROW(Pipeline(Db(), c), std::invalid_argument);  // 9 > kMaxObjects
}

TEST(Pipeline, ConfigLoadsFromYamlWithLocatedErrors) {
  const auto c = config::LoadString<PipelineConfig>(
      "objects:\n  - color: ball\n    refine: true\n  - color: yellow\n    open_size: 1\n"
      "method: halir-flusser\n",
      "vision.yaml");
  ASSERT_EQ(c.objects.size(), 2u);
  EXPECT_EQ(c.objects[1].open_size, 1);
  EXPECT_EQ(c.method, FitMethod::kHalirFlusser);
  try {
    config::LoadString<PipelineConfig>("objects:\n  - color: ball\n    open_size: 4\n", "vision.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("objects[0].open_size"), std::string::npos);
  }
}

TEST(Pipeline, ConfigHoldsAtMostKMaxObjects) {
  const auto objects = [](int n) {
    std::string text = "objects:\n";
    for (int i = 0; i < n; ++i) text += "  - color: ball\n";
    return text;
  };
  EXPECT_EQ(config::LoadString<PipelineConfig>(objects(kMaxObjects), "vision.yaml").objects.size(),
            static_cast<std::size_t>(kMaxObjects));
  try {
    config::LoadString<PipelineConfig>(objects(kMaxObjects + 1), "vision.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "vision.yaml");
    EXPECT_EQ(e.key(), "objects");
    EXPECT_EQ(e.line(), 2);
    EXPECT_NE(e.message().find("9 objects; at most 8"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cubreach::vision
