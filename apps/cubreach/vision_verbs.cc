// `cubreach vision learn-color|detect|fit-ellipse`: learn colours into the colour database,
// detect coloured balls in an image (with an overlay of the fitted ellipse, as in D3.5's
// Fig. 5), and fit an ellipse to points read from standard input.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>
#include <string>
#include <system_error>
#include <tuple>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "apps/cubreach/verbs.h"
#include "core/numeric_table.h"
#include "vision/color_database.h"
#include "vision/color_model.h"
#include "vision/image_io.h"
#include "vision/pipeline.h"
#include "vision/point_list.h"

namespace cubreach::cli {

namespace {

namespace fs = std::filesystem;
using vision::ColorDatabase;

// "A,B,..." of `n` integers.
std::vector<int> ParseInts(const std::string& text, std::size_t n, const char* option,
                           const char* shape) {
  std::vector<int> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = text.find(',', pos);
    const std::string field =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    std::size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(field, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (field.empty() || used != field.size()) {
      throw ExitError{
          2, fmt::format("{} {}: '{}' is not an integer; expected {}", option, text, field, shape)};
    }
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (out.size() != n) {
    throw ExitError{2, fmt::format("{} {}: expected {} ({} integers)", option, text, shape, n)};
  }
  return out;
}

// Bad input (an unreadable image, a corrupt database) ends the verb with exit code 2 and the
// error's own message, which names the file and where in it.
template <typename F>
auto Checked(F&& f) {
  try {
    return f();
  } catch (const vision::ImageError& e) {
    throw ExitError{2, e.what()};
  } catch (const config::ConfigError& e) {
    throw ExitError{2, fmt::format("colour database: {}", e.what())};
  } catch (const std::system_error& e) {
    throw ExitError{2, e.what()};
  }
}

vision::FitMethod ParseMethod(const std::string& name) {
  for (const auto& [method, text] : config::EnumNames<vision::FitMethod>::kNames) {
    if (name == text) return method;
  }
  throw ExitError{
      2, fmt::format("--method {}: expected edfe, b2ac or halir-flusser", config::Excerpt(name))};
}

// ---------------------------------------------------------------------------------------------

struct LearnArgs {
  std::string image, mask, roi, name, db, value_range;
  std::string camera;  ///< a daemon config: grab a pair from its cameras instead of --image
  std::string show;    ///< write the masks of both eyes here
  double min_likelihood{vision::ObjectConfig{}.min_likelihood};
  double timeout_s{5.0};
  int hue_bins{30};
  int saturation_bins{32};
};

// What a colour selects in one image: the pixels at or above the likelihood, the largest
// connected blob, and the mean likelihood inside `roi` (when given).
struct Selection {
  cv::Mat mask;  ///< CV_8UC1, 255 where selected
  int pixels{0};
  int blob_pixels{0};
  cv::Point2d blob_centre{0, 0};
  double roi_likelihood{0.0};
};

Selection Select(const cv::Mat& bgr, const vision::ColorModel& model, double min_likelihood,
                 const cv::Rect& roi = {}) {
  cv::Mat hsv, likelihood;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  vision::BackProject(hsv, model, &likelihood);
  Selection s;
  cv::threshold(likelihood, s.mask, std::max(0.0, 255.0 * min_likelihood - 0.5), 255,
                cv::THRESH_BINARY);
  s.pixels = cv::countNonZero(s.mask);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(s.mask, labels, stats, centroids, 8);
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) > s.blob_pixels) {
      s.blob_pixels = stats.at<int>(i, cv::CC_STAT_AREA);
      s.blob_centre = cv::Point2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1));
    }
  }
  if (roi.area() > 0) s.roi_likelihood = cv::mean(likelihood(roi))[0] / 255.0;
  return s;
}

// The left image of a pair from a daemon config's cameras (and the right one).
std::pair<cv::Mat, cv::Mat> GrabPair(const LearnArgs& a) {
  std::string name;
  const std::unique_ptr<hal::StereoCamera> camera = OpenConfiguredCameras(a.camera, &name);
  hal::StereoFrame frame;
  const hal::Status status = camera->Grab(&frame, static_cast<std::int64_t>(a.timeout_s * 1e9));
  if (status != hal::Status::kOk) {
    const std::string why = camera->last_error();
    throw ExitError{1, fmt::format("no pair from {}: {}", name,
                                   why.empty() ? std::string(hal::ToString(status)) : why)};
  }
  fmt::print("grabbed pair {} from {}\n", frame.sequence, name);
  return {frame.left.clone(), frame.right.clone()};
}

// A region drawn with the mouse when a display exists; empty otherwise.
cv::Rect DrawnRegion(const cv::Mat& image, const std::string& name) {
  if (std::getenv("DISPLAY") == nullptr && std::getenv("WAYLAND_DISPLAY") == nullptr) return {};
  const std::string window =
      fmt::format("cubreach: drag a box inside the '{}' object, then Enter", name);
  const cv::Rect r = cv::selectROI(window, image, true, false);
  cv::destroyWindow(window);
  return r;
}

// Warns about the colours of the database that take the new colour's pixels for theirs: the
// pipeline would confuse them.
void WarnAboutOverlaps(const ColorDatabase& db, const vision::ColorModel& model,
                       const cv::Mat& image, const cv::Mat& region, double min_likelihood) {
  cv::Mat hsv;
  cv::cvtColor(image, hsv, cv::COLOR_BGR2HSV);
  const int total = cv::countNonZero(region);
  for (const vision::ColorModel& other : db.colors()) {
    if (other.name == model.name || total == 0) continue;
    cv::Mat likelihood, taken;
    vision::BackProject(hsv, other, &likelihood);
    cv::threshold(likelihood, taken, std::max(0.0, 255.0 * min_likelihood - 0.5), 255,
                  cv::THRESH_BINARY);
    const double fraction = cv::countNonZero(taken & region) / static_cast<double>(total);
    if (fraction > 0.05) {
      fmt::print(
          "warning: colour '{}' of the database takes {:.0f} % of the pixels '{}' was "
          "learnt from: the two will be confused (learn them under the same light, "
          "narrow --value-range, or give one object another colour)\n",
          other.name, 100.0 * fraction, model.name);
    }
  }
}

void LearnColor(const LearnArgs& a) {
  cv::Mat image, right;
  if (a.camera.empty()) {
    image = Checked([&] { return vision::ReadImage(a.image); });
  } else {
    std::tie(image, right) = GrabPair(a);
  }
  vision::LearnOptions options;
  options.hue_bins = a.hue_bins;
  options.saturation_bins = a.saturation_bins;
  if (!a.value_range.empty()) {
    const std::vector<int> v = ParseInts(a.value_range, 2, "--value-range", "LO,HI");
    options.value_min = v[0];
    options.value_max = v[1];
  }
  const std::string from = a.camera.empty() ? a.image : a.camera + "'s left eye";
  vision::ColorModel model;
  cv::Rect rect;
  cv::Mat region;  // the learning pixels
  try {
    if (!a.mask.empty()) {
      region = Checked([&] { return vision::ReadMask(a.mask, image.size()); });
      model = vision::LearnColor(image, region, a.name, options);
      model.source = fmt::format("{}, mask {}", from, a.mask);
    } else {
      if (!a.roi.empty()) {
        const std::vector<int> r = ParseInts(a.roi, 4, "--roi", "X,Y,W,H");
        rect = cv::Rect(r[0], r[1], r[2], r[3]);
      } else {
        rect = DrawnRegion(image, a.name);
        if (rect.area() == 0) {
          throw ExitError{2,
                          "vision learn-color: no display to draw the region in: give --roi "
                          "X,Y,W,H (--camera ... --show DIR writes the pair to pick it from)"};
        }
      }
      model = vision::LearnColor(image, rect, a.name, options);
      model.source =
          fmt::format("{}, region {},{},{},{}", from, rect.x, rect.y, rect.width, rect.height);
      region = cv::Mat::zeros(image.size(), CV_8UC1);
      region(rect & cv::Rect(0, 0, image.cols, image.rows)).setTo(255);
    }
  } catch (const std::invalid_argument& e) {
    throw ExitError{2, e.what()};
  }
  ColorDatabase db;
  // A corrupt file is an error (it is not replaced, and nothing in it is lost).
  if (fs::exists(a.db)) db = Checked([&] { return ColorDatabase::Load(a.db); });
  WarnAboutOverlaps(db, model, image, region, a.min_likelihood);
  const bool replaced = db.Put(model);
  Checked([&] {
    db.Save(a.db);
    return 0;
  });
  fmt::print("learned colour '{}' from {} pixels (value {}–{}) into {}{}\n", model.name,
             model.pixels, model.value_min, model.value_max, a.db,
             replaced ? " (replacing the previous one)" : "");
  // What it selects now, in both eyes when there are two.
  std::vector<std::pair<const char*, cv::Mat>> eyes{{"left", image}};
  if (!right.empty()) eyes.emplace_back("right", right);
  if (!a.show.empty()) fs::create_directories(a.show);
  for (const auto& [eye, bgr] : eyes) {
    const Selection s =
        Select(bgr, model, a.min_likelihood, eye == std::string("left") ? rect : cv::Rect{});
    fmt::print(
        "{} eye: {} pixels at likelihood >= {}, the largest blob {} pixels at ({:.1f}, {:.1f})",
        eye, s.pixels, a.min_likelihood, s.blob_pixels, s.blob_centre.x, s.blob_centre.y);
    if (eye == std::string("left") && rect.area() > 0) {
      fmt::print("; mean likelihood in the region {:.2f}", s.roi_likelihood);
    }
    fmt::print("\n");
    if (!a.show.empty()) {
      cv::Mat overlay = bgr.clone();
      overlay.setTo(cv::Scalar(255, 0, 255), s.mask);
      cv::imwrite((fs::path(a.show) / fmt::format("{}-{}.png", a.name, eye)).string(), bgr);
      cv::imwrite((fs::path(a.show) / fmt::format("{}-{}-mask.png", a.name, eye)).string(),
                  overlay);
    }
  }
}

// ---------------------------------------------------------------------------------------------

struct DetectArgs {
  std::string image, db, overlay, method{"edfe"};
  std::vector<std::string> colors;
  double min_likelihood{vision::ObjectConfig{}.min_likelihood};
  int open_size{3};
  bool json{false};
  bool no_refine{false};
};

nlohmann::json ToJson(const std::string& color, const vision::Detection& d) {
  nlohmann::json j;
  j["color"] = color;
  j["found"] = d.found;
  j["status"] = vision::ToString(d.status);
  if (d.status == vision::DetectionStatus::kFitFailed)
    j["fit_status"] = vision::ToString(d.fit_status);
  if (d.found) {
    j["center"] = {d.u_px, d.v_px};
    j["semi_axes"] = {d.semi_major_px, d.semi_minor_px};
    j["angle_deg"] = d.angle_rad * 180.0 / std::numbers::pi;
    j["fit_rms_px"] = d.fit_rms_px;
    j["boundary_points"] = d.boundary_points;
    j["inlier_fraction"] = d.inlier_fraction;
  }
  if (d.area_px > 0) {
    j["area_px"] = d.area_px;
    j["centroid"] = {d.centroid_u_px, d.centroid_v_px};
    j["bbox"] = {d.bbox_x, d.bbox_y, d.bbox_width, d.bbox_height};
    j["border_fraction"] = d.border_fraction;
  }
  return j;
}

int Detect(const DetectArgs& a) {
  cv::Mat image = Checked([&] { return vision::ReadImage(a.image); });
  const ColorDatabase db = Checked([&] { return ColorDatabase::Load(a.db); });
  vision::PipelineConfig config;
  config.method = ParseMethod(a.method);
  for (const std::string& c : a.colors) {
    vision::ObjectConfig o;
    o.color = c;
    o.min_likelihood = a.min_likelihood;
    o.open_size = a.open_size;
    o.refine = !a.no_refine;
    config.objects.push_back(o);
  }
  std::unique_ptr<vision::Pipeline> pipeline;
  try {
    pipeline = std::make_unique<vision::Pipeline>(db, config);
  } catch (const vision::UnknownColorError& e) {
    throw ExitError{2, e.what()};
  } catch (const std::invalid_argument& e) {
    throw ExitError{2, e.what()};
  }
  vision::EyeDetections dets;
  pipeline->Detect(image, &dets);
  bool all_found = true;
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < a.colors.size(); ++i) {
    const vision::Detection& d = dets.objects[i];
    all_found = all_found && d.found;
    if (a.json) {
      out.push_back(ToJson(a.colors[i], d));
    } else if (d.found) {
      fmt::print(
          "{}: centre ({:.3f}, {:.3f}) px, semi-axes {:.3f} × {:.3f} px, angle {:.2f}°, "
          "area {} px, fit RMS {:.3f} px, border {:.0f} %\n",
          a.colors[i], d.u_px, d.v_px, d.semi_major_px, d.semi_minor_px,
          d.angle_rad * 180.0 / std::numbers::pi, d.area_px, d.fit_rms_px,
          100.0 * d.border_fraction);
    } else {
      fmt::print("{}: not found ({}{})\n", a.colors[i], vision::ToString(d.status),
                 d.status == vision::DetectionStatus::kFitFailed
                     ? fmt::format(": {}", vision::ToString(d.fit_status))
                     : std::string());
    }
  }
  if (a.json) fmt::print("{}\n", out.dump(2));
  if (!a.overlay.empty()) {
    cv::Mat drawn = image.clone();
    for (std::size_t i = 0; i < a.colors.size(); ++i) {
      vision::DrawDetection(dets.objects[i], a.colors[i], &drawn);
    }
    Checked([&] {
      vision::WriteImage(a.overlay, drawn);
      return 0;
    });
  }
  return all_found ? 0 : 1;
}

// ---------------------------------------------------------------------------------------------

struct FitArgs {
  std::string method{"edfe"};
  bool refine{false};
};

int FitEllipseFromStdin(const FitArgs& a) {
  std::vector<vision::Point2d> points;
  try {
    points = vision::ParsePointList(std::cin, "<stdin>");
  } catch (const files::TableError& e) {
    throw ExitError{2, fmt::format("{} (expected one \"x y\" pair per line)", e.what())};
  }
  vision::FitOptions options;
  options.method = ParseMethod(a.method);
  options.refine = a.refine;
  const vision::FitResult fit = vision::FitEllipse(points, options);
  if (!fit.ok()) {
    fmt::print(stderr, "no ellipse: {}\n", vision::DescribeFailure(fit));
    return 1;
  }
  const vision::Ellipse& e = fit.ellipse;
  fmt::print("{:.6f} {:.6f} {:.6f} {:.6f} {:.6f}\n", e.cx, e.cy, e.a, e.b,
             e.angle * 180.0 / std::numbers::pi);
  return 0;
}

}  // namespace

void AddVisionVerbs(CLI::App* app) {
  CLI::App* vision = app->add_subcommand(
      "vision", "Colour database, ball detection and ellipse fitting on single images");
  vision->require_subcommand(1);

  auto learn = std::make_shared<LearnArgs>();
  CLI::App* l = vision->add_subcommand(
      "learn-color",
      "Learn a colour (H–S histogram with a value range) from an image region "
      "and store it in a colour database (created if missing, written atomically)");
  auto* image = l->add_option("--image", learn->image, "Image showing the object");
  auto* camera = l->add_option("--camera", learn->camera,
                               "A cubreachd config: grab a pair from its cameras (opencv, shm, "
                               "files), learn from the left eye, show both")
                     ->check(CLI::ExistingFile);
  image->excludes(camera);
  camera->excludes(image);
  auto* mask = l->add_option("--mask", learn->mask, "Mask image: non-zero where the object is");
  auto* roi = l->add_option("--roi", learn->roi, "Region X,Y,W,H (pixels) inside the object");
  mask->excludes(roi);
  roi->excludes(mask);
  l->add_option("--name", learn->name, "Colour name (letters, digits, _ - .)")->required();
  l->add_option("--db", learn->db, "Colour database file (YAML)")->required();
  l->add_option("--hue-bins", learn->hue_bins, "Histogram bins over hue")->capture_default_str();
  l->add_option("--saturation-bins", learn->saturation_bins, "Histogram bins over saturation")
      ->capture_default_str();
  l->add_option("--value-range", learn->value_range,
                "Accepted value (brightness) range LO,HI in 0–255 (default: from the pixels)");
  l->add_option("--show", learn->show,
                "Write each eye's image and the new colour's mask over it here (PNG)");
  l->add_option("--min-likelihood", learn->min_likelihood,
                "Likelihood (fraction of the histogram peak) a pixel needs to be selected")
      ->capture_default_str();
  l->add_option("--timeout", learn->timeout_s, "With --camera: wait this long for a pair [s]");
  l->callback([learn, image, camera, mask, roi] {
    if (image->count() == 0 && camera->count() == 0) {
      throw ExitError{2, "vision learn-color: give --image FILE or --camera CONFIG"};
    }
    if (mask->count() == 0 && roi->count() == 0 && camera->count() == 0) {
      throw ExitError{2, "vision learn-color: give --mask MASK or --roi X,Y,W,H"};
    }
    LearnColor(*learn);
  });

  auto detect = std::make_shared<DetectArgs>();
  CLI::App* d = vision->add_subcommand(
      "detect",
      "Find coloured balls in an image: blob, EDFE ellipse, quality (exit code 1 "
      "when an object is not found)");
  d->add_option("--image", detect->image, "Image (BGR; any format OpenCV reads)")->required();
  d->add_option("--db", detect->db, "Colour database file")->required();
  d->add_option("--color", detect->colors, "Colour to detect (repeat for several objects)")
      ->required();
  d->add_option("--overlay", detect->overlay, "Write the image with the fitted ellipses here");
  d->add_flag("--json", detect->json, "Print the detections as JSON");
  d->add_option("--method", detect->method, "Ellipse fitter: edfe, b2ac or halir-flusser")
      ->capture_default_str();
  d->add_option("--min-likelihood", detect->min_likelihood,
                "Back-projection threshold (fraction of the histogram peak)")
      ->capture_default_str();
  d->add_option("--open-size", detect->open_size, "Opening kernel side: 1, 3, 5 or 7")
      ->capture_default_str();
  d->add_flag("--no-refine", detect->no_refine, "Skip the geometric refinement of the fit");
  d->callback([detect] {
    const int code = Detect(*detect);
    if (code != 0) throw ExitError{code, ""};
  });

  auto fit = std::make_shared<FitArgs>();
  CLI::App* f = vision->add_subcommand(
      "fit-ellipse",
      "Fit an ellipse to \"x y\" lines on standard input; prints "
      "\"cx cy a b angle_deg\" (a ≥ b semi-axes, angle of a from the x axis)");
  f->add_option("--method", fit->method, "edfe, b2ac or halir-flusser")->capture_default_str();
  f->add_flag("--refine", fit->refine, "Refine by orthogonal-distance least squares");
  f->callback([fit] {
    const int code = FitEllipseFromStdin(*fit);
    if (code != 0) throw ExitError{code, ""};
  });
}

}  // namespace cubreach::cli
