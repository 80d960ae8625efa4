// The `cubreach vision` verbs, run as a user runs them: learn-color (mask and region),
// detect (text, JSON, overlay), fit-ellipse (standard input), and their bad-input errors.

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/build_paths.h"
#include "vision/ellipse/ellipse.h"
#include "vision/testing/synthetic_scene.h"

namespace cubreach::vision {
namespace {

namespace fs = std::filesystem;
using testing::Ball;
using testing::HsvToBgr;
using testing::RenderScene;
using testing::SceneOptions;

struct Result {
  int code;
  std::string out, err;
};

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("cubreach-vision-cli-{}", ::getpid());
    fs::create_directories(dir_);
    SceneOptions o;
    o.avoid_hues = {2.0};
    o.seed = 5;
    ball_ = {171.3, 96.6, 24.0, HsvToBgr(2.0, 0.85, 0.9)};
    auto scene = RenderScene(o, std::span<const Ball>(&ball_, 1));
    cv::imwrite((dir_ / "scene.png").string(), scene.bgr);
    cv::imwrite((dir_ / "mask.png").string(), scene.visible_masks[0]);
    o.seed = 6;
    const Ball other{100.2, 150.9, 20.0, ball_.bgr};
    cv::imwrite((dir_ / "other.png").string(),
                RenderScene(o, std::span<const Ball>(&other, 1)).bgr);
  }
  void TearDown() override { fs::remove_all(dir_); }

  Result Run(const std::string& args, const std::string& stdin_text = "") {
    const fs::path in = dir_ / "stdin.txt", out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    std::ofstream(in) << stdin_text;
    // No display: a region is never drawn in a window.
    const std::string command =
        fmt::format("cd '{}' && env -u DISPLAY -u WAYLAND_DISPLAY '{}' {} < '{}' > '{}' 2> '{}'",
                    dir_.string(), CUBREACH_EXE, args, in.string(), out.string(), err.string());
    const int status = std::system(command.c_str());
    auto slurp = [](const fs::path& p) {
      std::ifstream f(p);
      std::stringstream s;
      s << f.rdbuf();
      return s.str();
    };
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }

  fs::path dir_;
  Ball ball_;
};

TEST_F(Cli, LearnsDetectsAndDrawsTheBall) {
  Result r =
      Run("vision learn-color --image scene.png --mask mask.png --name ball --db colors.yaml");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("learned colour 'ball'"), std::string::npos);
  r = Run(
      "vision learn-color --image scene.png --roi 165,90,12,12 --name ball-core --db colors.yaml");
  ASSERT_EQ(r.code, 0) << r.err;
  r = Run("vision learn-color --image scene.png --mask mask.png --name ball --db colors.yaml");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("replacing"), std::string::npos);

  r = Run("vision detect --image other.png --db colors.yaml --color ball --json --overlay out.png");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_TRUE(j[0]["found"].get<bool>());
  EXPECT_NEAR(j[0]["center"][0].get<double>(), 100.2, 0.3);
  EXPECT_NEAR(j[0]["center"][1].get<double>(), 150.9, 0.3);
  EXPECT_NEAR(j[0]["semi_axes"][0].get<double>(), 20.0, 0.7);
  const cv::Mat overlay = cv::imread((dir_ / "out.png").string());
  const cv::Mat original = cv::imread((dir_ / "other.png").string());
  ASSERT_FALSE(overlay.empty());
  EXPECT_EQ(overlay.size(), original.size());
  // The ellipse is drawn in green on the ball's outline.
  const cv::Vec3b on_outline = overlay.at<cv::Vec3b>(151, 120);
  EXPECT_GT(on_outline[1], 150) << on_outline;

  r = Run("vision detect --image other.png --db colors.yaml --color ball");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("ball: centre (100."), std::string::npos) << r.out;
}

// `learn-color --camera`: a pair from a daemon config's cameras (the `files` backend on a
// `cubreach sim --record` folder), the region around where the simulator says the ball is,
// the new colour's selection in both eyes, and a warning when a colour of the database takes
// the new one's pixels.
TEST_F(Cli, LearnsAColourFromTheCamerasOfADaemonConfigAndWarnsWhenTwoOverlap) {
  const std::string scenario = std::string(CUBREACH_SOURCE_DIR) + "/config/scenarios/default.yaml";
  Result r = Run(fmt::format("sim --scenario '{}' --duration 0.05 --record rec", scenario));
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  std::ifstream truth_file(dir_ / "rec" / "truth.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(truth_file, line));
  const nlohmann::json truth = nlohmann::json::parse(line);
  std::array<cv::Point2d, 2> ball;
  std::array<double, 2> radius{};  // of the ball's outline [px]
  for (std::size_t e = 0; e < 2; ++e) {
    const auto& eye = truth.at("ball").at("eyes").at(e);
    ball[e] = cv::Point2d(eye.at("uv").at(0).get<double>(), eye.at("uv").at(1).get<double>());
    radius[e] = eye.at("outline").at("semi_major").get<double>();
  }
  std::ofstream(dir_ / "cameras.yaml")
      << "robot:\n  backend: fake\ncameras:\n  backend: files\n"
      << "  options:\n    dir: " << (dir_ / "rec").string() << "\n";
  // A 10 x 10 region on the ball's lit upper half.
  const std::string roi =
      fmt::format("{},{},10,10", std::lround(ball[0].x) - 5, std::lround(ball[0].y) - 12);
  r = Run("vision learn-color --camera cameras.yaml --roi " + roi +
          " --name ball --db colors.yaml --show shown");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(r.out.find("warning"), std::string::npos) << r.out;  // the database was empty
  for (std::size_t e = 0; e < 2; ++e) {
    const std::string eye = e == 0 ? "left" : "right";
    const std::size_t at = r.out.find(eye + " eye: ");
    ASSERT_NE(at, std::string::npos) << r.out;
    int pixels = 0, blob = 0;
    double u = 0, v = 0;
    ASSERT_EQ(std::sscanf(
                  r.out.c_str() + at + eye.size(),
                  " eye: %d pixels at likelihood >= %*f, the largest blob %d pixels at (%lf, %lf)",
                  &pixels, &blob, &u, &v),
              4)
        << r.out;
    // The blob is the ball's lit part (its shaded bottom is darker than the region learnt
    // from): most of the disc, its centre on the ball.
    EXPECT_GT(blob, 0.3 * std::numbers::pi * radius[e] * radius[e]) << eye;
    EXPECT_GE(pixels, blob);
    EXPECT_LT(std::hypot(u - ball[e].x, v - ball[e].y), radius[e]) << eye << " eye: " << r.out;
    EXPECT_TRUE(fs::exists(dir_ / "shown" / ("ball-" + eye + "-mask.png"))) << eye;
  }
  // The same ball learnt again under another name: the database's 'ball' takes its pixels.
  r = Run("vision learn-color --camera cameras.yaml --roi " + roi + " --name red --db colors.yaml");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("warning: colour 'ball' of the database takes 100 % of the pixels 'red'"),
            std::string::npos)
      << r.out;
  // Without a region and without a display: told how to give one.
  r = Run("vision learn-color --camera cameras.yaml --name ball --db colors.yaml", "");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no display to draw the region in: give --roi"), std::string::npos) << r.err;
}

TEST_F(Cli, FitsAnEllipseToPointsOnStandardInput) {
  const Ellipse e{50.0, 40.0, 30.0, 10.0, 0.5};
  std::string points;
  for (int i = 0; i < 40; ++i) {
    const Point2d p = e.PointAt(0.1 + 0.15 * i);
    points += fmt::format("{:.9f} {:.9f}\n", p.x, p.y);
  }
  for (const char* method : {"edfe", "halir-flusser"}) {
    const Result r = Run(fmt::format("vision fit-ellipse --method {}", method), points);
    ASSERT_EQ(r.code, 0) << r.err;
    double cx, cy, a, b, angle;
    std::istringstream in(r.out);
    ASSERT_TRUE(in >> cx >> cy >> a >> b >> angle) << r.out;
    EXPECT_NEAR(cx, 50.0, 1e-4);
    EXPECT_NEAR(cy, 40.0, 1e-4);
    EXPECT_NEAR(a, 30.0, 1e-4);
    EXPECT_NEAR(b, 10.0, 1e-4);
    EXPECT_NEAR(angle, 0.5 * 180.0 / 3.14159265358979, 1e-3);
  }
  const Result refined = Run("vision fit-ellipse --refine", points);
  EXPECT_EQ(refined.code, 0) << refined.err;
  const Result few = Run("vision fit-ellipse", "1 2\n3 4\n5 1\n");
  EXPECT_EQ(few.code, 1);
  EXPECT_NE(few.err.find("too few points (3"), std::string::npos) << few.err;
  const Result line = Run("vision fit-ellipse", "0 0\n1 1\n2 2\n3 3\n4 4\n5 5\n");
  EXPECT_EQ(line.code, 1);
  EXPECT_NE(line.err.find("collinear"), std::string::npos) << line.err;
  const Result bad = Run("vision fit-ellipse", "1 2\n3 4\n5 six\n");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("<stdin>:3:3"), std::string::npos) << bad.err;
  const Result method = Run("vision fit-ellipse --method magic", points);
  EXPECT_EQ(method.code, 2);
  EXPECT_NE(method.err.find("edfe, b2ac or halir-flusser"), std::string::npos);
}

// Issue 16: at 1e10 the default fitter printed "362.04 181.02" for a 40 × 20 ellipse and
// exited 0; at 1e12 the points cannot be fitted in double precision and the verb says so.
TEST_F(Cli, FitEllipseFarFromTheOriginIsExactOrRefused) {
  auto points_at = [](double offset) {
    const Ellipse e{offset, offset, 40.0, 20.0, 0.3};
    std::string text;
    for (int i = 0; i < 100; ++i) {
      const Point2d p = e.PointAt(2.0 * 3.14159265358979 * i / 100);
      text += fmt::format("{:.17g} {:.17g}\n", p.x, p.y);
    }
    return text;
  };
  const Result near = Run("vision fit-ellipse", points_at(1e10));
  ASSERT_EQ(near.code, 0) << near.err;
  double cx, cy, a, b;
  std::istringstream in(near.out);
  ASSERT_TRUE(in >> cx >> cy >> a >> b) << near.out;
  EXPECT_NEAR(a, 40.0, 1e-4);
  EXPECT_NEAR(b, 20.0, 1e-4);
  for (const char* method : {"edfe", "b2ac", "halir-flusser"}) {
    const Result far = Run(fmt::format("vision fit-ellipse --method {}", method), points_at(1e12));
    EXPECT_EQ(far.code, 1) << method << ": " << far.out;
    EXPECT_NE(far.err.find("too large for the points' spread"), std::string::npos) << far.err;
  }
}

// Issue 16: a NUL byte in a point line said nothing clear; a 1 MB junk value came back whole.
TEST_F(Cli, FitEllipseBadPointLinesGetShortClearErrors) {
  Result r = Run("vision fit-ellipse", std::string("1 2\n3 4\0\n", 9));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("<stdin>:2:4: a NUL byte"), std::string::npos) << r.err;
  r = Run("vision fit-ellipse", "1 2\n3 " + std::string(1 << 20, 'z') + "\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("<stdin>:2:3:"), std::string::npos) << r.err.substr(0, 300);
  EXPECT_LT(r.err.size(), 300u) << r.err.substr(0, 300);
  r = Run("vision fit-ellipse --method " + std::string(100000, 'm'), "1 2\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_LT(r.err.size(), 300u) << r.err.substr(0, 300);
}

TEST_F(Cli, BadInputGetsAClearError) {
  ASSERT_EQ(
      Run("vision learn-color --image scene.png --mask mask.png --name ball --db colors.yaml").code,
      0);
  Result r = Run("vision detect --image scene.png --db colors.yaml --color purple");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown colour 'purple'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("known colours: ball"), std::string::npos) << r.err;

  std::ofstream(dir_ / "empty.png").close();
  r = Run("vision detect --image empty.png --db colors.yaml --color ball");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("empty.png"), std::string::npos) << r.err;
  r = Run("vision detect --image nothere.png --db colors.yaml --color ball");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("nothere.png: no such image file"), std::string::npos) << r.err;

  std::ofstream(dir_ / "corrupt.yaml") << "format: cubreach-color-database\nversion: 1\ncolors:\n"
                                          "  - name: x\n    hue_bins: zero\n";
  r = Run("vision detect --image scene.png --db corrupt.yaml --color ball");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("corrupt.yaml:5:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("hue_bins"), std::string::npos) << r.err;
  // learn-color does not overwrite a corrupt database.
  r = Run("vision learn-color --image scene.png --mask mask.png --name ball --db corrupt.yaml");
  EXPECT_EQ(r.code, 2);
  std::ifstream still(dir_ / "corrupt.yaml");
  std::stringstream text;
  text << still.rdbuf();
  EXPECT_NE(text.str().find("hue_bins: zero"), std::string::npos);

  r = Run("vision learn-color --image scene.png --roi 1,2,3 --name x --db colors.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("X,Y,W,H"), std::string::npos) << r.err;
  r = Run("vision learn-color --image scene.png --name x --db colors.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--mask"), std::string::npos) << r.err;
  r = Run("vision learn-color --image scene.png --roi 310,230,40,40 --name x --db colors.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not inside"), std::string::npos) << r.err;

  // Not found is a result: exit code 1, and the reason.
  const cv::Mat grey(240, 320, CV_8UC3, cv::Scalar(90, 90, 90));
  cv::imwrite((dir_ / "grey.png").string(), grey);
  r = Run("vision detect --image grey.png --db colors.yaml --color ball --json");
  EXPECT_EQ(r.code, 1);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j[0]["found"].get<bool>());
  EXPECT_EQ(j[0]["status"].get<std::string>(), "no pixels of the colour");
}

}  // namespace
}  // namespace cubreach::vision
