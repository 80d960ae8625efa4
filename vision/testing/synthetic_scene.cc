#include "vision/testing/synthetic_scene.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

namespace cubreach::vision::testing {

cv::Vec3d HsvToBgr(double hue, double saturation, double value) {
  const double h = std::fmod(hue * 2.0, 360.0) / 60.0;  // OpenCV hue → sextant
  const double c = value * saturation;
  const double x = c * (1.0 - std::abs(std::fmod(h, 2.0) - 1.0));
  double r = 0, g = 0, b = 0;
  if (h < 1) {
    r = c, g = x;
  } else if (h < 2) {
    r = x, g = c;
  } else if (h < 3) {
    g = c, b = x;
  } else if (h < 4) {
    g = x, b = c;
  } else if (h < 5) {
    r = x, b = c;
  } else {
    r = c, b = x;
  }
  const double m = value - c;
  return {255.0 * (b + m), 255.0 * (g + m), 255.0 * (r + m)};
}

namespace {

double HueDistance(double a, double b) {
  const double d = std::abs(std::fmod(a - b + 360.0, 180.0));
  return std::min(d, 180.0 - d);
}

bool InsideConvex(const std::vector<cv::Point2d>& poly, double x, double y) {
  // Same side of every edge (either orientation).
  int sign = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const cv::Point2d& a = poly[i];
    const cv::Point2d& b = poly[(i + 1) % poly.size()];
    const double cross = (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x);
    const int s = cross > 0 ? 1 : (cross < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

// Blends a layer into the image: at each pixel of `box`, `sample(x, y, &colour)` says whether
// the sub-sample at (x, y) is covered and its colour.
template <typename Sample>
void Composite(cv::Mat* image, std::vector<cv::Mat>* coverages, cv::Mat* own, const cv::Rect& box,
               int ss, Sample sample) {
  const cv::Rect clipped = box & cv::Rect(0, 0, image->cols, image->rows);
  for (int py = clipped.y; py < clipped.y + clipped.height; ++py) {
    cv::Vec3d* row = image->ptr<cv::Vec3d>(py);
    for (int px = clipped.x; px < clipped.x + clipped.width; ++px) {
      cv::Vec3d sum(0, 0, 0);
      int hits = 0;
      for (int j = 0; j < ss; ++j) {
        for (int i = 0; i < ss; ++i) {
          // Pixel (px, py) covers [px − ½, px + ½] × [py − ½, py + ½].
          const double x = px - 0.5 + (i + 0.5) / ss, y = py - 0.5 + (j + 0.5) / ss;
          cv::Vec3d c;
          if (sample(x, y, &c)) {
            sum += c;
            ++hits;
          }
        }
      }
      if (hits == 0) continue;
      const double cov = static_cast<double>(hits) / (ss * ss);
      row[px] = row[px] * (1.0 - cov) + sum * (1.0 / (ss * ss));
      for (cv::Mat& m : *coverages) m.at<double>(py, px) *= 1.0 - cov;
      if (own != nullptr) own->at<double>(py, px) = cov;
    }
  }
}

}  // namespace

Scene RenderScene(const SceneOptions& opt, std::span<const Ball> balls,
                  std::span<const Occluder> occluders) {
  std::mt19937_64 rng(opt.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Background: a low-saturation gradient, then clutter.
  cv::Mat back(opt.height, opt.width, CV_8UC3);
  const double base_hue = 180.0 * u(rng);
  for (int y = 0; y < opt.height; ++y) {
    for (int x = 0; x < opt.width; ++x) {
      const double t = 0.5 * (static_cast<double>(x) / opt.width + static_cast<double>(y) / opt.height);
      const cv::Vec3d c = HsvToBgr(base_hue, 0.12, 0.35 + 0.4 * t);
      back.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<std::uint8_t>(c[0]),
                                           cv::saturate_cast<std::uint8_t>(c[1]),
                                           cv::saturate_cast<std::uint8_t>(c[2]));
    }
  }
  for (int k = 0; k < opt.clutter_shapes; ++k) {
    double hue = 0.0;
    for (int tries = 0; tries < 100; ++tries) {
      hue = 180.0 * u(rng);
      bool ok = true;
      for (double a : opt.avoid_hues) ok = ok && HueDistance(hue, a) >= opt.hue_gap;
      if (ok) break;
    }
    const double sat = u(rng) < 0.3 ? 0.1 * u(rng) : 0.3 + 0.6 * u(rng);
    const cv::Vec3d c = HsvToBgr(hue, sat, 0.25 + 0.7 * u(rng));
    const cv::Scalar colour(c[0], c[1], c[2]);
    const cv::Point centre(static_cast<int>(opt.width * u(rng)), static_cast<int>(opt.height * u(rng)));
    const int w = 5 + static_cast<int>(0.18 * opt.width * u(rng));
    const int h = 5 + static_cast<int>(0.18 * opt.height * u(rng));
    if (u(rng) < 0.5) {
      cv::rectangle(back, {centre.x - w, centre.y - h}, {centre.x + w, centre.y + h}, colour, cv::FILLED, cv::LINE_AA);
    } else {
      cv::ellipse(back, centre, {w, h}, 180.0 * u(rng), 0, 360, colour, cv::FILLED, cv::LINE_AA);
    }
  }
  cv::Mat image;
  back.convertTo(image, CV_64FC3);

  Scene scene;
  std::vector<cv::Mat> coverages;
  cv::Vec3d light = opt.light;
  light /= cv::norm(light);
  const int ss = std::max(1, opt.supersample);
  for (const Ball& ball : balls) {
    cv::Mat own = cv::Mat::zeros(opt.height, opt.width, CV_64F);
    const cv::Rect box(static_cast<int>(std::floor(ball.cx - ball.radius - 1)),
                       static_cast<int>(std::floor(ball.cy - ball.radius - 1)),
                       static_cast<int>(2 * ball.radius + 4), static_cast<int>(2 * ball.radius + 4));
    const double r2 = ball.radius * ball.radius;
    Composite(&image, &coverages, &own, box, ss, [&](double x, double y, cv::Vec3d* c) {
      const double dx = x - ball.cx, dy = y - ball.cy, d2 = dx * dx + dy * dy;
      if (d2 > r2) return false;
      const double nz = std::sqrt(std::max(0.0, 1.0 - d2 / r2));
      const double lambert = std::max(0.0, (dx * light[0] + dy * light[1]) / ball.radius + nz * light[2]);
      *c = ball.bgr * (opt.ambient + (1.0 - opt.ambient) * lambert);
      return true;
    });
    coverages.push_back(own);
  }
  for (const Occluder& occ : occluders) {
    if (occ.polygon.size() < 3) continue;
    double x0 = occ.polygon[0].x, x1 = x0, y0 = occ.polygon[0].y, y1 = y0;
    for (const cv::Point2d& p : occ.polygon) {
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
    const cv::Rect box(static_cast<int>(std::floor(x0)) - 1, static_cast<int>(std::floor(y0)) - 1,
                       static_cast<int>(x1 - x0) + 4, static_cast<int>(y1 - y0) + 4);
    Composite(&image, &coverages, nullptr, box, ss, [&](double x, double y, cv::Vec3d* c) {
      if (!InsideConvex(occ.polygon, x, y)) return false;
      *c = occ.bgr;
      return true;
    });
  }
  if (opt.blur_sigma > 0.0) cv::GaussianBlur(image, image, {0, 0}, opt.blur_sigma);
  if (opt.noise_sigma > 0.0) {
    cv::Mat noise(image.size(), CV_64FC3);
    cv::RNG cv_rng(opt.seed * 7919 + 17);
    cv_rng.fill(noise, cv::RNG::NORMAL, 0.0, opt.noise_sigma);
    image += noise;
  }
  image.convertTo(scene.bgr, CV_8UC3);  // rounds and saturates
  for (const cv::Mat& c : coverages) {
    cv::Mat m = c >= 0.5;
    scene.visible_masks.push_back(m);
  }
  return scene;
}

}  // namespace cubreach::vision::testing
