// The colour database: learning from a mask or a region, the file format (versioned, exact
// round trip, atomic writes) and every kind of bad input.

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/config_schema.h"
#include "vision/color_database.h"
#include "vision/testing/synthetic_scene.h"

namespace cubreach::vision {
namespace {

namespace fs = std::filesystem;
using testing::Ball;
using testing::HsvToBgr;
using testing::RenderScene;
using testing::SceneOptions;

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("cubreach-vision-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

testing::Scene BallScene(double hue, std::uint64_t seed) {
  SceneOptions o;
  o.seed = seed;
  o.avoid_hues = {hue};
  const Ball ball{160.0, 120.0, 30.0, HsvToBgr(hue, 0.85, 0.9)};
  return RenderScene(o, std::span<const Ball>(&ball, 1));
}

TEST(ColorModel, LearnsANormalisedHueSaturationHistogramFromAMask) {
  const auto scene = BallScene(60.0, 1);
  const ColorModel m = LearnColor(scene.bgr, scene.visible_masks[0], "green");
  EXPECT_EQ(m.name, "green");
  EXPECT_EQ(m.histogram.size(), static_cast<std::size_t>(m.hue_bins * m.saturation_bins));
  EXPECT_FLOAT_EQ(*std::max_element(m.histogram.begin(), m.histogram.end()), 1.0f);
  EXPECT_FALSE(CheckColorModel(m).has_value());
  EXPECT_GT(m.pixels, 2000);  // π·30² ≈ 2800 pixels, minus the darkest
  // The mass sits at the ball's hue (60 in OpenCV units: bin 10 of 30).
  int best = 0;
  for (int h = 0; h < m.hue_bins; ++h) {
    for (int s = 0; s < m.saturation_bins; ++s) {
      if (m.at(h, s) == 1.0f) best = h;
    }
  }
  EXPECT_NEAR(best, 10, 1);
  // Shading darkens the ball to about 30 % of its albedo's value (230): the learned value
  // range starts below that.
  EXPECT_LT(m.value_min, 0.3 * 230);
  EXPECT_EQ(m.value_max, 255);
}

TEST(ColorModel, LearnsFromARegionAndHonoursAnExplicitValueRange) {
  const auto scene = BallScene(120.0, 2);
  LearnOptions options;
  options.value_min = 50;
  options.value_max = 240;
  options.hue_bins = 18;
  options.saturation_bins = 16;
  const ColorModel m = LearnColor(scene.bgr, cv::Rect(150, 110, 20, 20), "blue", options);
  EXPECT_EQ(m.value_min, 50);
  EXPECT_EQ(m.value_max, 240);
  EXPECT_EQ(m.hue_bins, 18);
  EXPECT_EQ(m.histogram.size(), 18u * 16u);
  EXPECT_LE(m.pixels, 400);
}

TEST(ColorModel, BadInputIsAnErrorThatSaysWhat) {
  const auto scene = BallScene(0.0, 3);
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { LearnColor(cv::Mat(), cv::Rect(0, 0, 5, 5), "x"); }).find("empty"),
            std::string::npos);
  cv::Mat grey(10, 10, CV_8UC1, cv::Scalar(0));
  EXPECT_NE(message([&] { LearnColor(grey, cv::Rect(0, 0, 5, 5), "x"); }).find("3-channel"),
            std::string::npos);
  EXPECT_NE(message([&] { LearnColor(scene.bgr, cv::Rect(300, 200, 50, 50), "x"); })
                .find("not inside"),
            std::string::npos);
  EXPECT_NE(message([&] { LearnColor(scene.bgr, cv::Mat(5, 5, CV_8UC1), "x"); }).find("size"),
            std::string::npos);
  cv::Mat tiny = cv::Mat::zeros(scene.bgr.size(), CV_8UC1);
  tiny(cv::Rect(160, 120, 3, 3)).setTo(255);
  EXPECT_NE(message([&] { LearnColor(scene.bgr, tiny, "x"); }).find("only 9 pixels"),
            std::string::npos);
  EXPECT_NE(message([&] { LearnColor(scene.bgr, scene.visible_masks[0], "bad name!"); })
                .find("not valid"),
            std::string::npos);
  LearnOptions bins;
  bins.hue_bins = 500;
  EXPECT_NE(message([&] { LearnColor(scene.bgr, scene.visible_masks[0], "x", bins); })
                .find("hue_bins"),
            std::string::npos);
}

TEST(ColorDatabase, SavesManyColoursAndReadsThemBackExactly) {
  TempDir dir;
  ColorDatabase db;
  for (auto [hue, name] : {std::pair{0.0, "red"}, {30.0, "yellow"}, {120.0, "blue"}}) {
    const auto scene = BallScene(hue, 10);
    EXPECT_FALSE(db.Put(LearnColor(scene.bgr, scene.visible_masks[0], name)));
  }
  const fs::path file = dir.path() / "colors.yaml";
  db.Save(file);
  const ColorDatabase back = ColorDatabase::Load(file);
  ASSERT_EQ(back.Names(), (std::vector<std::string>{"red", "yellow", "blue"}));
  for (const ColorModel& m : db.colors()) {
    const ColorModel& b = back.Get(m.name);
    EXPECT_EQ(b.histogram, m.histogram) << m.name;  // bit for bit
    EXPECT_EQ(b.value_min, m.value_min);
    EXPECT_EQ(b.value_max, m.value_max);
    EXPECT_EQ(b.pixels, m.pixels);
  }
  EXPECT_EQ(back.source(), file.string());
  // Replacing a colour keeps the others; nothing else is left in the folder.
  ColorDatabase again = back;
  EXPECT_TRUE(again.Put(back.Get("red")));
  again.Save(file);
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);
  EXPECT_EQ(ColorDatabase::Load(file).Names().size(), 3u);
  EXPECT_TRUE(again.Remove("yellow"));
  EXPECT_FALSE(again.Remove("yellow"));
  EXPECT_EQ(again.Names(), (std::vector<std::string>{"red", "blue"}));
}

TEST(ColorDatabase, AnUnknownNameListsTheKnownOnes) {
  const auto scene = BallScene(90.0, 11);
  ColorDatabase db;
  db.Put(LearnColor(scene.bgr, scene.visible_masks[0], "cyan"));
  db.Put(LearnColor(scene.bgr, scene.visible_masks[0], "teal"));
  try {
    db.Get("magenta");
    FAIL() << "no error";
  } catch (const UnknownColorError& e) {
    EXPECT_NE(std::string(e.what()).find("'magenta'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("cyan, teal"), std::string::npos);
  }
  EXPECT_EQ(db.Find("magenta"), nullptr);
  try {
    ColorDatabase().Get("x");
    FAIL() << "no error";
  } catch (const UnknownColorError& e) {
    EXPECT_NE(std::string(e.what()).find("none"), std::string::npos);
  }
}

// Each corrupt file is rejected with file:line:column, the key and what was wrong.
TEST(ColorDatabase, CorruptFilesAreLocatedErrors) {
  const auto scene = BallScene(60.0, 12);
  ColorDatabase db;
  db.Put(LearnColor(scene.bgr, scene.visible_masks[0], "green"));
  const std::string good = db.ToText();
  EXPECT_EQ(ColorDatabase::Parse(good, "good.yaml").Names().size(), 1u);

  auto error = [](const std::string& text) {
    try {
      ColorDatabase::Parse(text, "colors.yaml");
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    return t;
  };
  const std::regex located(R"(^colors\.yaml:\d+:\d+: )");
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {replace("version: 1", "version: 2"), "unsupported colour database version 2"},
      {replace("format: cubreach-color-database", "format: something-else"), "cubreach-color-database"},
      {replace("hue_bins: 30", "hue_bins: 31"), "rows; expected hue_bins = 31"},
      {replace("saturation_bins: 32", "saturation_bins: 33"), "saturation_bins = 33"},
      {replace("value_min:", "value_min: 300 #"), "[0, 255]"},
      {replace("name: green", "name: green\n    colour: typo"), "unknown key 'colour'"},
      {replace("      - [", "      - [x, "), "expected a number"},
      {replace("pixels:", "pixels: -4 #"), "pixels"},
      {good + "  - name: green\n    hue_bins: 1\n    saturation_bins: 1\n    histogram: [[1]]\n",
       "appears twice"},
      {"format: cubreach-color-database\nversion: 1\ncolors:\n  - name: x\n    hue_bins: 1\n"
       "    saturation_bins: 2\n    histogram: [[0, 0]]\n",
       "every value is 0"},
      {"format: cubreach-color-database\nversion: 1\ncolors:\n  - name: x\n    hue_bins: 1\n"
       "    saturation_bins: 2\n    histogram: [[0.5, 1.5]]\n",
       "expected [0, 1]"},
      {"format: cubreach-color-database\nversion: 1\ncolors:\n  - name: 'a b'\n    hue_bins: 1\n"
       "    saturation_bins: 1\n    histogram: [[1]]\n",
       "not valid"},
  };
  for (const Case& c : cases) {
    const std::string e = error(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in: " << e;
    EXPECT_TRUE(std::regex_search(e, located)) << e;
  }
  // Not YAML, empty, or not there at all.
  EXPECT_NE(error("colors: [[[").find("YAML"), std::string::npos);
  EXPECT_NE(error("").find("empty"), std::string::npos);
  try {
    ColorDatabase::Load("/nonexistent/colors.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/colors.yaml"), std::string::npos);
  }
}

}  // namespace
}  // namespace cubreach::vision
