// bench/vision_ellipse: the ellipse fitters' speed (points per second) beside OpenCV's three
// (fitEllipse, fitEllipseAMS, fitEllipseDirect) from the same run, and the accuracy tables of
// the reference protocol (docs/vision.md): random ellipses at arcs of 360°, 270°, 180° and 90°
// with noise 0–1 px, and the fixed ellipse of the reference's §6 (centre (250, 250), semi-axes
// 100 and 50, 30°; 100 points; 200 trials per row; std::mt19937 seeded 12345) whose OpenCV
// rows can be compared with the figures recorded there for OpenCV 4.6.0.

#include <time.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/ellipse/fit.h"

namespace {

using namespace cubreach::vision;
constexpr double kPi = std::numbers::pi;

double CpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

Ellipse FromRotatedRect(const cv::RotatedRect& r) {
  return Canonical(Ellipse{r.center.x, r.center.y, r.size.width / 2.0, r.size.height / 2.0,
                           r.angle * kPi / 180.0});
}

struct Method {
  std::string name;
  std::function<bool(const std::vector<Point2d>&, const std::vector<cv::Point2f>&, Ellipse*)> fit;
};

std::vector<Method> Methods() {
  auto ours = [](FitMethod m, bool refine) {
    return [m, refine](const std::vector<Point2d>& p, const std::vector<cv::Point2f>&, Ellipse* e) {
      FitOptions o;
      o.method = m;
      o.refine = refine;
      o.compute_rms = false;
      const FitResult r = FitEllipse(p, o);
      *e = r.ellipse;
      return r.ok();
    };
  };
  auto theirs = [](cv::RotatedRect (*f)(cv::InputArray)) {
    return [f](const std::vector<Point2d>&, const std::vector<cv::Point2f>& p, Ellipse* e) {
      *e = FromRotatedRect(f(p));
      return std::isfinite(e->cx) && std::isfinite(e->a);
    };
  };
  return {{"EDFE", ours(FitMethod::kEdfe, false)},
          {"EDFE + geometric refinement", ours(FitMethod::kEdfe, true)},
          {"B2AC (as published)", ours(FitMethod::kB2ac, false)},
          {"Halíř–Flusser", ours(FitMethod::kHalirFlusser, false)},
          {"OpenCV fitEllipse", theirs(&cv::fitEllipse)},
          {"OpenCV fitEllipseAMS", theirs(&cv::fitEllipseAMS)},
          {"OpenCV fitEllipseDirect", theirs(&cv::fitEllipseDirect)}};
}

std::vector<Point2d> Sample(const Ellipse& e, int n, double arc, double start, double sigma,
                            std::mt19937* rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<Point2d> pts;
  const bool full = arc >= 2 * kPi - 1e-9;
  for (int i = 0; i < n; ++i) {
    Point2d p = e.PointAt(start + (full ? arc * i / n : arc * i / (n - 1)));
    p.x += sigma * noise(*rng);
    p.y += sigma * noise(*rng);
    pts.push_back(p);
  }
  return pts;
}

std::vector<cv::Point2f> ToCv(const std::vector<Point2d>& p) {
  std::vector<cv::Point2f> out;
  for (const Point2d& q : p) out.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y));
  return out;
}

void Speed(double seconds) {
  const auto methods = Methods();
  fmt::print("\n--- speed: points per second (noisy full ellipses, σ = 0.5 px; CPU time) ---\n");
  fmt::print("{:<30}", "method");
  for (int n : {20, 100, 1000}) fmt::print(" {:>14}", fmt::format("N = {}", n));
  fmt::print("   ratio to fitEllipseDirect at N = 100\n");
  std::vector<std::vector<double>> rates(methods.size());
  for (std::size_t m = 0; m < methods.size(); ++m) {
    for (int n : {20, 100, 1000}) {
      std::mt19937 rng(1);
      std::vector<std::vector<Point2d>> sets;
      std::vector<std::vector<cv::Point2f>> cv_sets;
      for (int k = 0; k < 64; ++k) {
        sets.push_back(Sample({320.0 + k, 240.0, 90.0, 50.0, 0.3 + 0.01 * k}, n, 2 * kPi, 0.0, 0.5, &rng));
        cv_sets.push_back(ToCv(sets.back()));
      }
      Ellipse e;
      long fits = 0;
      const double t0 = CpuSeconds();
      while (CpuSeconds() - t0 < seconds / 3.0) {
        for (std::size_t k = 0; k < sets.size(); ++k) methods[m].fit(sets[k], cv_sets[k], &e);
        fits += static_cast<long>(sets.size());
      }
      rates[m].push_back(static_cast<double>(fits) * n / (CpuSeconds() - t0));
    }
  }
  const double anchor = rates.back()[1];
  for (std::size_t m = 0; m < methods.size(); ++m) {
    fmt::print("{:<30}", methods[m].name);
    for (double r : rates[m]) fmt::print(" {:>14.3g}", r);
    fmt::print("   {:.2f}×\n", rates[m][1] / anchor);
  }
}

struct Cell {
  std::vector<double> centre, axis;
  int failures{0};
};

std::string Format(const Cell& c) {
  if (c.centre.empty()) return fmt::format("all {} failed", c.failures);
  auto q = [](std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * v.size()))];
  };
  std::string s = fmt::format("{:.2f}/{:.2f} ({:.1f}/{:.1f})", q(c.centre, 0.5), q(c.axis, 0.5),
                              q(c.centre, 0.95), q(c.axis, 0.95));
  if (c.failures > 0) s += fmt::format(" F{}", c.failures);
  return s;
}

void Accuracy(bool random_ellipses, int trials) {
  const auto methods = Methods();
  fmt::print("\n--- accuracy, {}: median centre/axis error px (95th percentile), F = failures ---\n",
             random_ellipses ? "random ellipses (semi-major 20–150 px, ratio 0.3–1, any angle, "
                               "random arc start), N = 100"
                             : "the reference's §6 ellipse: centre (250, 250), 100 × 50, 30°, arcs "
                               "from t = 0, N = 100");
  fmt::print("{:<10}", "arc σ");
  for (const Method& m : methods) fmt::print(" {:>24.24}", m.name);
  fmt::print("\n");
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<double> sigmas =
      random_ellipses ? std::vector<double>{0.0, 0.1, 0.25, 0.5, 1.0} : std::vector<double>{0.0, 0.5, 2.0};
  const std::vector<double> arcs =
      random_ellipses ? std::vector<double>{360, 270, 180, 90} : std::vector<double>{360, 180, 90};
  for (double arc : arcs) {
    for (double sigma : sigmas) {
      std::vector<Cell> cells(methods.size());
      for (int t = 0; t < trials; ++t) {
        Ellipse truth{250.0, 250.0, 100.0, 50.0, kPi / 6};
        double start = 0.0;
        if (random_ellipses) {
          truth.a = 20.0 + 130.0 * u(rng);
          truth.b = truth.a * (0.3 + 0.7 * u(rng));
          truth.cx = 160.0 + 320.0 * u(rng);
          truth.cy = 120.0 + 240.0 * u(rng);
          truth.angle = kPi * u(rng);
          start = 2 * kPi * u(rng);
        }
        const auto pts = Sample(truth, 100, arc * kPi / 180.0, start, sigma, &rng);
        const auto cv_pts = ToCv(pts);
        for (std::size_t m = 0; m < methods.size(); ++m) {
          Ellipse e;
          if (!methods[m].fit(pts, cv_pts, &e)) {
            ++cells[m].failures;
            continue;
          }
          cells[m].centre.push_back(std::hypot(e.cx - truth.cx, e.cy - truth.cy));
          cells[m].axis.push_back(std::max(std::abs(e.a - truth.a), std::abs(e.b - truth.b)));
        }
      }
      fmt::print("{:<10}", fmt::format("{}° {}", arc, sigma));
      for (const Cell& c : cells) fmt::print(" {:>24}", Format(c));
      fmt::print("\n");
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Ellipse fitters: speed and accuracy beside OpenCV's"};
  double seconds = 6.0;
  int trials = 200;
  app.add_option("--seconds", seconds, "CPU seconds for the speed table")->capture_default_str();
  app.add_option("--trials", trials, "Trials per accuracy cell")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  cv::setNumThreads(1);
  fmt::print("ellipse fitters, one thread; OpenCV {}\n", CV_VERSION);
  Speed(seconds);
  Accuracy(true, trials);
  Accuracy(false, trials);
  return 0;
}
