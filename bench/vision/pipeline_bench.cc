// bench/vision_pipeline: the whole pipeline per stereo pair (ball + 5 markers, both eyes) at
// 320 × 240 and 640 × 480 on one core, side by side with its anchor from the same run: the
// bare chain of OpenCV calls (cvtColor, then per colour calcBackProject, threshold, opening,
// connectedComponentsWithStats, findContours on the largest blob, fitEllipse). Also our
// reference path (the same OpenCV calls with our blob fit), and the fast pipeline with search
// windows around predicted positions (as the forward model gives them). Prints pairs/s, the
// ratio to the bare chain, the centre errors against the ground truth, and checks that the
// fast pipeline gives the reference path's detections bit for bit.
//
// Throughput is measured in CPU time of the pinned thread (CLOCK_THREAD_CPUTIME_ID), so that
// other work on the machine does not count against either side; wall time is also shown.

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/pipeline.h"
#include "vision/testing/synthetic_scene.h"

namespace {

using namespace cubreach::vision;
using cubreach::vision::testing::Ball;
using cubreach::vision::testing::HsvToBgr;
using cubreach::vision::testing::RenderScene;
using cubreach::vision::testing::SceneOptions;

constexpr double kHues[6] = {2.0, 30.0, 60.0, 90.0, 120.0, 150.0};
const char* const kNames[6] = {"ball", "m1", "m2", "m3", "m4", "m5"};

double CpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}
double WallSeconds() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

SceneOptions Options(int width, std::uint64_t seed) {
  SceneOptions o;
  o.width = width;
  o.height = width * 3 / 4;
  o.seed = seed;
  o.avoid_hues.assign(std::begin(kHues), std::end(kHues));
  o.hue_gap = 12.0;
  return o;
}

struct Pair {
  cv::Mat image[2];
  std::vector<Ball> truth[2];  // ball, then the 5 markers
};

// A ball and a hand with five markers, seen from two eyes 68 mm apart (a disparity shift),
// over clutter with same-coloured distractors.
std::vector<Pair> MakePairs(int width, int count) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double s = width / 320.0;
  std::vector<Pair> pairs;
  for (int k = 0; k < count; ++k) {
    Pair p;
    const double bx = width * (0.25 + 0.2 * u(rng)), by = width * 0.75 * (0.35 + 0.3 * u(rng));
    const double br = s * (12.0 + 10.0 * u(rng));
    const double hx = width * (0.6 + 0.1 * u(rng)), hy = width * 0.75 * (0.3 + 0.2 * u(rng));
    for (int e = 0; e < 2; ++e) {
      const double disparity = e == 0 ? 0.0 : -s * 12.0;
      std::vector<Ball> balls{{bx + disparity, by, br, HsvToBgr(kHues[0], 0.85, 0.9)}};
      for (int i = 1; i < 6; ++i) {
        balls.push_back({hx + disparity + s * 9.0 * i, hy + s * 11.0 * i, s * (3.0 + 1.5 * u(rng)),
                         HsvToBgr(kHues[i], 0.85, 0.9)});
      }
      p.truth[e] = balls;
      for (int d = 0; d < 4; ++d) {
        balls.push_back({width * u(rng), width * 0.75 * u(rng), s * (2.0 + 2.0 * u(rng)),
                         HsvToBgr(kHues[d % 6], 0.85, 0.9)});
      }
      p.image[e] = RenderScene(Options(width, 1000 + 2 * static_cast<std::uint64_t>(k) +
                                                  static_cast<std::uint64_t>(e)),
                               balls)
                       .bgr;
    }
    pairs.push_back(p);
  }
  return pairs;
}

// The anchor: the bare chain of OpenCV calls, fitEllipse on the largest blob's contour.
struct BareChain {
  std::vector<cv::Mat> hists;
  std::vector<ColorModel> models;
  cv::Mat hsv, bp, mask, labels, stats, centroids, blob;
  cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  std::vector<std::vector<cv::Point>> contours;

  void Detect(const cv::Mat& bgr, std::array<cv::Point2d, 6>* centres, std::array<bool, 6>* found) {
    cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
    for (std::size_t i = 0; i < models.size(); ++i) {
      BackProject(hsv, models[i], &bp);
      cv::threshold(bp, mask, 255.0 * 0.02, 255, cv::THRESH_BINARY);
      if (i == 0) cv::morphologyEx(mask, mask, cv::MORPH_OPEN, kernel);
      const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
      (*found)[i] = false;
      if (n <= 1) continue;
      int best = 1;
      for (int l = 2; l < n; ++l) {
        if (stats.at<int>(l, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = l;
      }
      cv::compare(labels, best, blob, cv::CMP_EQ);
      cv::findContours(blob, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
      if (contours.empty() || contours[0].size() < 5) continue;
      const cv::RotatedRect r = cv::fitEllipse(contours[0]);
      (*centres)[i] = {r.center.x, r.center.y};
      (*found)[i] = true;
    }
  }
};

struct Errors {
  std::vector<double> ball, markers;
  int missed{0};
  void Add(int object, bool found, double du, double dv) {
    if (!found) {
      ++missed;
      return;
    }
    (object == 0 ? ball : markers).push_back(std::hypot(du, dv));
  }
  static std::string Summary(std::vector<double> v) {
    if (v.empty()) return "-";
    std::sort(v.begin(), v.end());
    return fmt::format("{:.3f} / {:.3f} / {:.3f}", v[v.size() / 2], v[v.size() * 95 / 100],
                       v.back());
  }
};

struct Timing {
  double cpu{0.0}, wall{0.0};
  int pairs{0};
  double pairs_per_s() const { return pairs / cpu; }
};

template <typename F>
Timing Measure(double seconds, int num_pairs, F&& run_pair) {
  Timing t;
  const double c0 = CpuSeconds(), w0 = WallSeconds();
  int k = 0;
  while (CpuSeconds() - c0 < seconds || k < num_pairs) {
    run_pair(k % num_pairs);
    ++k;
  }
  t.cpu = CpuSeconds() - c0;
  t.wall = WallSeconds() - w0;
  t.pairs = k;
  return t;
}

// `profile`: "" runs everything; "whole" or "windows" times only that fast-pipeline mode (for
// perf, without the OpenCV paths in the profile).
// Every field of every detection, exactly (hex floats), for comparing two builds.
void Dump(std::FILE* f, const EyeDetections& d) {
  for (int i = 0; i < d.num_objects; ++i) {
    const Detection& o = d.objects[static_cast<std::size_t>(i)];
    fmt::print(f,
               "{} {} {} {} {:a} {:a} {:a} {:a} {:a} {} {:a} {:a} {} {} {} {} {} {:a} {:a} {:a}\n",
               o.found, static_cast<int>(o.status), static_cast<int>(o.fit_status), o.window_used,
               o.u_px, o.v_px, o.semi_major_px, o.semi_minor_px, o.angle_rad, o.area_px,
               o.centroid_u_px, o.centroid_v_px, o.bbox_x, o.bbox_y, o.bbox_width, o.bbox_height,
               o.boundary_points, o.fit_rms_px, o.border_fraction, o.inlier_fraction);
  }
}

void RunSize(int width, double seconds, int num_pairs, const std::string& profile,
             std::FILE* dump) {
  const int height = width * 3 / 4;
  fmt::print("\n=== {}×{}, ball + 5 markers, both eyes ===\n", width, height);
  // Colours learned from rendered images with ground-truth masks, as the demo does.
  ColorDatabase db;
  PipelineConfig config;
  for (int i = 0; i < 6; ++i) {
    const Ball b{width / 2.0, height / 2.0, width / 320.0 * 25.0, HsvToBgr(kHues[i], 0.85, 0.9)};
    const auto scene = RenderScene(Options(width, 50 + static_cast<std::uint64_t>(i)),
                                   std::span<const Ball>(&b, 1));
    db.Put(LearnColor(scene.bgr, scene.visible_masks[0], kNames[i]));
    ObjectConfig o;
    o.color = kNames[i];
    o.min_likelihood = 0.02;
    if (i > 0) o.open_size = 1;
    config.objects.push_back(o);
  }
  const double t_build = WallSeconds();
  Pipeline pipeline(db, config);
  fmt::print("class table built in {:.0f} ms ({:.1f} % of the 8×8×8 cells mixed)\n",
             1e3 * (WallSeconds() - t_build), 100.0 * pipeline.mixed_cell_fraction());
  const std::vector<Pair> pairs = MakePairs(width, num_pairs);
  BareChain bare;
  bare.models = pipeline.models();
  std::vector<ColorModel> models = pipeline.models();

  if (!profile.empty()) {
    EyeDetections out;
    const int n = static_cast<int>(pairs.size());
    const bool use_windows = profile == "windows";
    std::vector<std::array<EyeWindows, 2>> windows(pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      for (int e = 0; e < 2; ++e) {
        for (int i = 0; i < 6; ++i) {
          const Ball& b = pairs[k].truth[e][static_cast<std::size_t>(i)];
          windows[k][static_cast<std::size_t>(e)][static_cast<std::size_t>(i)] =
              SearchWindow::Around(b.cx, b.cy, 1.5 * b.radius + 6.0);
        }
      }
    }
    const Timing t = Measure(seconds, n, [&](int k) {
      for (int e = 0; e < 2; ++e) {
        const cv::Mat& im = pairs[static_cast<std::size_t>(k)].image[e];
        if (use_windows) {
          pipeline.Detect(im, windows[static_cast<std::size_t>(k)][static_cast<std::size_t>(e)],
                          &out);
        } else {
          pipeline.Detect(im, &out);
        }
      }
    });
    fmt::print("fast pipeline, {}: {:.0f} pairs/s\n", profile, t.pairs_per_s());
    return;
  }

  // Accuracy and exactness first (one pass over the pairs).
  Errors e_bare, e_ref, e_fast, e_win;
  bool identical = true;
  std::mt19937 rng(3);
  std::normal_distribution<double> prediction_noise(0.0, 2.0);
  std::vector<std::array<EyeWindows, 2>> windows(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    for (int e = 0; e < 2; ++e) {
      for (int i = 0; i < 6; ++i) {
        // A forward-model prediction 2 px off (σ), a window of 1.5 radii + 6 px around it.
        const Ball& b = pairs[k].truth[e][static_cast<std::size_t>(i)];
        windows[k][static_cast<std::size_t>(e)][static_cast<std::size_t>(i)] = SearchWindow::Around(
            b.cx + prediction_noise(rng), b.cy + prediction_noise(rng), 1.5 * b.radius + 6.0);
      }
    }
  }
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    for (int e = 0; e < 2; ++e) {
      std::array<cv::Point2d, 6> c{};
      std::array<bool, 6> f{};
      bare.Detect(pairs[k].image[e], &c, &f);
      EyeDetections ref, fast, win;
      DetectReference(pairs[k].image[e], models, config, &ref);
      pipeline.Detect(pairs[k].image[e], &fast);
      pipeline.Detect(pairs[k].image[e], windows[k][static_cast<std::size_t>(e)], &win);
      if (dump != nullptr) Dump(dump, fast), Dump(dump, win);
      for (int i = 0; i < 6; ++i) {
        const Ball& b = pairs[k].truth[e][static_cast<std::size_t>(i)];
        const auto& r = ref.objects[static_cast<std::size_t>(i)];
        const auto& d = fast.objects[static_cast<std::size_t>(i)];
        const auto& w = win.objects[static_cast<std::size_t>(i)];
        e_bare.Add(i, f[static_cast<std::size_t>(i)], c[static_cast<std::size_t>(i)].x - b.cx,
                   c[static_cast<std::size_t>(i)].y - b.cy);
        e_ref.Add(i, r.found, r.u_px - b.cx, r.v_px - b.cy);
        e_fast.Add(i, d.found, d.u_px - b.cx, d.v_px - b.cy);
        e_win.Add(i, w.found, w.u_px - b.cx, w.v_px - b.cy);
        identical = identical && r.found == d.found && r.u_px == d.u_px && r.v_px == d.v_px &&
                    r.semi_major_px == d.semi_major_px && r.area_px == d.area_px;
      }
    }
  }

  // Throughput.
  std::array<cv::Point2d, 6> c{};
  std::array<bool, 6> f{};
  EyeDetections out;
  const int n = static_cast<int>(pairs.size());
  const Timing t_bare = Measure(seconds, n, [&](int k) {
    bare.Detect(pairs[static_cast<std::size_t>(k)].image[0], &c, &f);
    bare.Detect(pairs[static_cast<std::size_t>(k)].image[1], &c, &f);
  });
  const Timing t_ref = Measure(seconds, n, [&](int k) {
    DetectReference(pairs[static_cast<std::size_t>(k)].image[0], models, config, &out);
    DetectReference(pairs[static_cast<std::size_t>(k)].image[1], models, config, &out);
  });
  const Timing t_fast = Measure(seconds, n, [&](int k) {
    pipeline.Detect(pairs[static_cast<std::size_t>(k)].image[0], &out);
    pipeline.Detect(pairs[static_cast<std::size_t>(k)].image[1], &out);
  });
  const Timing t_win = Measure(seconds, n, [&](int k) {
    pipeline.Detect(pairs[static_cast<std::size_t>(k)].image[0],
                    windows[static_cast<std::size_t>(k)][0], &out);
    pipeline.Detect(pairs[static_cast<std::size_t>(k)].image[1],
                    windows[static_cast<std::size_t>(k)][1], &out);
  });

  fmt::print("{:<44} {:>10} {:>9} {:>8}   {:<26} {:<26} {}\n", "", "pairs/s", "wall/s", "ratio",
             "ball centre err med/p95/max", "marker centre err", "missed");
  auto row = [&](const char* name, const Timing& t, const Errors& err) {
    fmt::print("{:<44} {:>10.0f} {:>9.0f} {:>7.2f}×   {:<26} {:<26} {}\n", name, t.pairs_per_s(),
               t.pairs / t.wall, t.pairs_per_s() / t_bare.pairs_per_s(), Errors::Summary(err.ball),
               Errors::Summary(err.markers), err.missed);
  };
  row("anchor: bare OpenCV chain + fitEllipse", t_bare, e_bare);
  row("ours, reference path (OpenCV calls + EDFE)", t_ref, e_ref);
  row("ours, fast pipeline, whole images", t_fast, e_fast);
  row("ours, fast pipeline, search windows", t_win, e_win);
  fmt::print("fast pipeline == reference path, every detection bit for bit: {}\n",
             identical ? "yes" : "NO");
  fmt::print("goal at 320×240: ≥ 1000 pairs/s\n");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Vision pipeline per stereo pair, ours beside the bare OpenCV chain"};
  double seconds = 2.0;
  int cpu = 0;
  std::string profile;
  int only_width = 0;
  int num_pairs = 8;
  std::string dump_path;
  app.add_option("--seconds", seconds, "CPU seconds per measurement")->capture_default_str();
  app.add_option("--cpu", cpu, "CPU to pin to (-1: none)")->capture_default_str();
  app.add_option("--profile", profile,
                 "Time only the fast pipeline in this mode (for perf): whole or windows")
      ->check(CLI::IsMember({"whole", "windows"}));
  app.add_option("--width", only_width, "Run only this image width (320 or 640; 0: both)")
      ->check(CLI::IsMember({0, 320, 640}));
  app.add_option("--pairs", num_pairs, "Stereo pairs rendered per size")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  app.add_option("--dump", dump_path,
                 "Write every detection field (hex floats) to this file, to compare builds");
  CLI11_PARSE(app, argc, argv);
  std::FILE* dump = dump_path.empty() ? nullptr : std::fopen(dump_path.c_str(), "w");
  cv::setNumThreads(1);  // one core for both sides
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (pthread_setaffinity_np(pthread_self(), sizeof set, &set) != 0) {
      fmt::print("note: could not pin to CPU {}\n", cpu);
    }
  }
  fmt::print("vision pipeline benchmark: one thread{}, OpenCV threads {}; throughput in CPU time\n",
             cpu >= 0 ? fmt::format(" pinned to CPU {}", cpu) : "", cv::getNumThreads());
  for (int width : {320, 640}) {
    if (only_width == 0 || width == only_width) RunSize(width, seconds, num_pairs, profile, dump);
  }
  if (dump != nullptr) std::fclose(dump);
  return 0;
}
