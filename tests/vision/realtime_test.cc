// Real-time discipline: the fitters and the triangulation never allocate; the pipeline does
// not allocate once its buffers have grown to the image and its largest blob.

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include <gtest/gtest.h>

#include "vision/ellipse/fit.h"
#include "vision/pipeline.h"
#include "vision/stereo.h"
#include "vision/testing/synthetic_scene.h"

// GCC 12 takes the malloc/free inside these replacements for a mismatched pair once it
// inlines them; they are the replacements, so the pair is right.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
}  // namespace

void* operator new(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace cubreach::vision {
namespace {

class CountAllocations {
 public:
  CountAllocations() {
    g_allocations = 0;
    g_counting = true;
  }
  ~CountAllocations() { g_counting = false; }
  long count() const { return g_allocations.load(); }
};

TEST(RealTime, FittersAndTriangulationDoNotAllocate) {
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0.0, 0.4);
  std::vector<Point2d> noisy, exact;
  const Ellipse e{120.0, 80.0, 40.0, 25.0, 0.7};
  for (int i = 0; i < 80; ++i) {
    const Point2d p = e.PointAt(0.05 * i);
    exact.push_back(p);
    noisy.push_back({p.x + n(rng), p.y + n(rng)});
  }
  hal::CameraIntrinsics k;
  k.distortion = {-0.1, 0.02, 0.0, 0.0, 0.0};
  Eigen::Isometry3d right = Eigen::Isometry3d::Identity();
  right.translation().x() = 0.068;
  CountAllocations count;
  for (FitMethod m : {FitMethod::kEdfe, FitMethod::kB2ac, FitMethod::kHalirFlusser}) {
    FitOptions o;
    o.method = m;
    o.refine = true;
    EXPECT_TRUE(FitEllipse(noisy, o).ok());
    (void)FitEllipse(exact, o);  // EDFE takes the perturbation path here
  }
  const Triangulation t =
      Triangulate(k, Eigen::Isometry3d::Identity(), {170.0, 120.0}, k, right, {140.0, 121.0});
  EXPECT_TRUE(t.ok());
  EXPECT_EQ(count.count(), 0);
}

TEST(RealTime, PipelineDoesNotAllocateInTheSteadyState) {
  using testing::Ball;
  const double hues[3] = {2.0, 60.0, 120.0};
  const char* names[3] = {"ball", "green", "blue"};
  ColorDatabase db;
  PipelineConfig config;
  for (int i = 0; i < 3; ++i) {
    testing::SceneOptions o;
    o.seed = 10 + static_cast<std::uint64_t>(i);
    o.avoid_hues.assign(hues, hues + 3);
    const Ball b{160.0, 120.0, 25.0, testing::HsvToBgr(hues[i], 0.85, 0.9)};
    const auto s = testing::RenderScene(o, std::span<const Ball>(&b, 1));
    db.Put(LearnColor(s.bgr, s.visible_masks[0], names[i]));
    ObjectConfig oc;
    oc.color = names[i];
    config.objects.push_back(oc);
  }
  Pipeline p(db, config);
  testing::SceneOptions o;
  o.seed = 3;
  o.avoid_hues.assign(hues, hues + 3);
  std::vector<Ball> balls{{100, 100, 20, testing::HsvToBgr(2.0, 0.85, 0.9)},
                          {220, 80, 5, testing::HsvToBgr(60.0, 0.85, 0.9)},
                          {240, 160, 5, testing::HsvToBgr(120.0, 0.85, 0.9)}};
  const auto scene = testing::RenderScene(o, balls);
  std::vector<testing::Ball> moved = balls;
  moved[0].cx += 7.3;
  const auto scene2 = testing::RenderScene(o, moved);
  EyeDetections d;
  EyeWindows w{};
  w[1] = SearchWindow::Around(220, 80, 12);
  for (int warm = 0; warm < 3; ++warm) {
    p.Detect(scene.bgr, &d);
    p.Detect(scene2.bgr, w, &d);
  }
  CountAllocations count;
  for (int k = 0; k < 5; ++k) {
    p.Detect(scene.bgr, &d);
    p.Detect(scene2.bgr, w, &d);
  }
  const long allocations = count.count();
  EXPECT_TRUE(d.objects[0].found && d.objects[1].found && d.objects[2].found);
  EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace cubreach::vision
