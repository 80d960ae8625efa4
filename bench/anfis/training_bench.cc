// Training speed on the forward-model problem size: 25,000 samples × 9 inputs, subtractive
// clustering to about 30 rules (genfis2), then 50 hybrid epochs, on all cores. Printed beside
// the goal (10 s on the 2-core machine); there is no published anchor for this size.
//
// The data imitate babbling: six arm joint angles and a 3-D head/eye fixation point → the
// image u-coordinate of a hand marker seen by a pinhole camera.

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "control/anfis/structure.h"
#include "control/anfis/thread_pool.h"
#include "control/anfis/training.h"

namespace cubreach::anfis {
namespace {

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Process CPU time (all threads): on a shared machine, wall time / CPU time shows how much of
// the machine the run actually got.
double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// A smooth 9 → 1 map shaped like the forward model: a 3-link arm (shoulder pitch/roll/yaw,
// elbow, wrist pitch/yaw), its marker projected into a camera looking from p.
double MarkerU(const double* q, const double* p) {
  const double l1 = 0.15, l2 = 0.14, l3 = 0.06;
  const double elbow = l1 * std::sin(q[0]) * std::cos(q[1]);
  const double x = elbow + l2 * std::sin(q[0] + q[3]) * std::cos(q[1] + q[2]) +
                   l3 * std::sin(q[0] + q[3] + q[4]) * std::cos(q[5]);
  const double y = l1 * std::sin(q[1]) + l2 * std::sin(q[1] + q[2]) + l3 * std::sin(q[5]);
  const double z = 0.35 + l1 * std::cos(q[0]) + l2 * std::cos(q[0] + q[3]) * 0.8;
  const double depth = z - p[2];
  return 160.0 + 257.0 * (x - p[0]) / depth + 10.0 * (y - p[1]);
}

Dataset MakeData(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double lo[9] = {-1.5, 0.0, -0.6, 0.3, -0.8, -0.6, -0.1, -0.1, -0.05};
  const double hi[9] = {0.2, 1.6, 0.8, 1.8, 0.8, 0.6, 0.1, 0.1, 0.05};
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Dataset d(9, "babbling (synthetic)");
  d.Reserve(n);
  double x[9];
  for (int s = 0; s < n; ++s) {
    for (int j = 0; j < 9; ++j) x[j] = lo[j] + (hi[j] - lo[j]) * u(rng);
    d.Add(std::span<const double>(x, 9), MarkerU(x, x + 6));
  }
  return d;
}

}  // namespace
}  // namespace cubreach::anfis

int main(int argc, char** argv) {
  using namespace cubreach::anfis;
  const double radius = argc > 1 ? std::atof(argv[1]) : 0.72;  // 30 rules on these data
  const int epochs = argc > 2 ? std::atoi(argv[2]) : 50;
  const Dataset data = MakeData(25000, 7);
  const Dataset check = MakeData(5000, 8);
  ThreadPool pool(0);
  std::printf(
      "anfis training benchmark: %d samples x %d inputs, cluster radius %g, %d epochs, %d "
      "threads\n",
      data.num_samples(), data.num_inputs(), radius, epochs, pool.size());
  const double c0 = CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  ClusterOptions options;
  options.radii = {radius};
  std::vector<std::string> warnings;
  const Model initial = Genfis2(data, options, &pool, &warnings);
  const auto t1 = std::chrono::steady_clock::now();
  const double c1 = CpuSeconds();
  TrainOptions train;
  train.epochs = epochs;
  train.pool = &pool;
  const TrainResult r = Train(initial, data, &check, train);
  const auto t2 = std::chrono::steady_clock::now();
  const double c2 = CpuSeconds();
  for (const auto& w : warnings) std::printf("  warning: %s\n", w.c_str());
  for (const auto& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  const double total = Seconds(t0, t2);
  std::printf("  rules %d, parameters %d\n", initial.num_rules(), initial.num_params());
  std::printf("  subtractive clustering + genfis2 LS   %7.2f s wall  %7.2f s CPU\n",
              Seconds(t0, t1), c1 - c0);
  std::printf(
      "  %d hybrid epochs                       %7.2f s wall  %7.2f s CPU (%.1f ms/epoch wall)\n",
      r.epochs_run, Seconds(t1, t2), c2 - c1, 1000.0 * Seconds(t1, t2) / r.epochs_run);
  std::printf("  RMSE (px) train %.4f -> %.4f, check %.4f -> %.4f\n", r.train_rmse.front(),
              r.best_train_rmse, r.check_rmse.front(), r.best_check_rmse);
  std::printf(
      "  %-38s %7.2f s wall  %7.2f s CPU   goal <= %4.1f s wall  ratio goal/ours %.2f  (%s)\n",
      "total", total, c2 - c0, 10.0, 10.0 / total, total <= 10.0 ? "met" : "NOT met");
  std::printf("  (CPU / wall = %.2f of %d cores: below %d the machine was shared during the run)\n",
              (c2 - c0) / total, pool.size(), pool.size());
  return 0;
}
