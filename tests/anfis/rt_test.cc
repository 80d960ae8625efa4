// The real-time path allocates nothing: every operator new in this test binary is counted, and
// the counter must not move across Evaluate, EvaluateWithGradient, the batch path, RLS updates
// and model exchange through ModelSlot.

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "control/anfis/model.h"
#include "control/anfis/model_slot.h"
#include "control/anfis/rls.h"
#include "control/anfis/structure.h"
#include "control/anfis/thread_pool.h"
#include "control/anfis/training.h"
#include "tests/anfis/test_models.h"
#include "tests/support/allocation_counter.h"

namespace cubreach::anfis {
namespace {

using testing::RandomInput;
using testing::RandomModel;

using test_support::Allocations;

TEST(AnfisRealTime, CounterSeesAllocations) {
  const long before = Allocations();
  auto p = std::make_unique<std::vector<double>>(100);
  EXPECT_GT(Allocations(), before);  // the counter works, so the zeros below mean something
  // The switched count (what the controller's and the daemon's tests use) counts only while on.
  test_support::ResetCountedAllocations();
  auto unseen = std::make_unique<int>(1);
  test_support::CountAllocations(true);
  auto seen = std::make_unique<int>(2);
  test_support::CountAllocations(false);
  auto unseen_too = std::make_unique<int>(3);
  EXPECT_EQ(test_support::CountedAllocations(), 1);
  // The nothrow forms are the counter's too (rt::ApplyRealtimeSettings uses new[] nothrow).
  test_support::CountAllocations(true);
  std::unique_ptr<unsigned char[]> buffer(new (std::nothrow) unsigned char[64]);
  test_support::CountAllocations(false);
  EXPECT_NE(buffer, nullptr);
  EXPECT_EQ(test_support::CountedAllocations(), 2);
}

TEST(AnfisRealTime, EvaluationAllocatesNothing) {
  std::mt19937_64 rng(1);
  // The forward-model shape (9 inputs, 30 gauss rules), a mixed grid and a zero-order grid.
  const Model models[] = {RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false),
                          RandomModel(rng, 4, true, 2, 0, MfType::kGbell, true),
                          RandomModel(rng, 3, true, 3, 0, MfType::kGbell, false, Order::kZero)};
  Workspace ws(9, 30, 270);
  std::vector<double> x = RandomInput(rng, 9);
  std::vector<double> grad(9);
  std::vector<double> batch_x(9 * 16);
  std::vector<double> batch_y(16);
  std::vector<double> batch_g(9 * 16);
  double sink = 0.0;
  for (const Model& m : models) {
    ASSERT_TRUE(ws.Fits(m));
    const std::span<const double> xi(x.data(), static_cast<std::size_t>(m.num_inputs()));
    const std::size_t nb = static_cast<std::size_t>(m.num_inputs()) * 16;
    const long before = Allocations();
    for (int k = 0; k < 1000; ++k) {
      x[0] = 0.001 * k;
      sink += m.Evaluate(xi, &ws);
      sink += m.EvaluateWithGradient(xi, std::span<double>(grad.data(), 6 < m.num_inputs() ? 6 : 1),
                                     &ws);
      sink += ws.max_firing_strength();
    }
    m.EvaluateBatch(std::span<const double>(batch_x.data(), nb), batch_y, &ws);
    m.EvaluateBatchWithGradient(std::span<const double>(batch_x.data(), nb), batch_y,
                                std::span<double>(batch_g.data(), nb), &ws);
    EXPECT_EQ(Allocations(), before) << m.num_inputs() << " inputs";
  }
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(AnfisRealTime, RlsUpdateAllocatesNothing) {
  std::mt19937_64 rng(2);
  Model model = RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false);
  RlsAdapter rls(model, {0.98, 1e3, 1e7});
  Workspace ws(model);
  const long before = Allocations();
  int accepted = 0;
  for (int k = 0; k < 200; ++k) {
    double x[9];
    for (double& v : x) v = std::uniform_real_distribution<double>(-1, 1)(rng);
    accepted += rls.Update(&model, x, 0.5 * x[0] - x[3], &ws) ? 1 : 0;
  }
  EXPECT_EQ(Allocations(), before);
  EXPECT_EQ(accepted, 200);
}

TEST(AnfisRealTime, ModelSlotReaderAllocatesAndFreesNothing) {
  std::mt19937_64 rng(3);
  const Model proto = RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false);
  ModelSlot slot;
  EXPECT_EQ(slot.Acquire(), nullptr);
  std::atomic<bool> done{false};
  std::atomic<int> seen{0};
  std::thread reader([&] {
    Workspace ws(proto);  // sized before the loop
    const std::vector<double> x = RandomInput(rng, 9);
    const long before = Allocations();
    double sink = 0.0;
    const Model* last = nullptr;
    while (!done.load()) {
      const Model* m = slot.Acquire();
      if (m != nullptr) {
        sink += m->Evaluate(x, &ws);
        if (m != last) seen.fetch_add(1);
        last = m;
      }
    }
    // The counter is global and the publisher allocates meanwhile, so the reader's own share
    // is checked single-threaded below.
    (void)before;
    EXPECT_TRUE(std::isfinite(sink));
  });
  for (int k = 0; k < 50; ++k) {
    auto m = std::make_unique<Model>(proto);
    m->mutable_consequents()[0] = k;
    slot.Publish(std::move(m));
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  done = true;
  reader.join();
  EXPECT_GT(seen.load(), 1);
  // Single-threaded check of the reader side: Acquire() with a fresh model pending.
  slot.Publish(std::make_unique<Model>(proto));
  const long before = Allocations();
  const Model* m = slot.Acquire();
  EXPECT_NE(m, nullptr);
  EXPECT_EQ(slot.Acquire(), m);
  EXPECT_EQ(Allocations(), before);
}

TEST(AnfisRealTime, TrainingAllocatesNothingPerSample) {
  // The same training on 400 and on 1600 samples makes the same number of allocations: every
  // buffer is sized once per run or per epoch, none per sample.
  auto make = [](int n) {
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Dataset d(3, "d");
    d.Reserve(n);
    for (int i = 0; i < n; ++i) {
      const double x[3] = {u(rng), u(rng), u(rng)};
      d.Add(x, std::sin(x[0]) + x[1] * x[2]);
    }
    return d;
  };
  const Dataset small = make(400);
  const Dataset large = make(1600);
  const Model initial = GridPartition(small, {});
  ThreadPool pool(2);
  TrainOptions options;
  options.epochs = 4;
  options.pool = &pool;
  auto count = [&](const Dataset& d) {
    const long before = Allocations();
    const TrainResult r = Train(initial, d, &d, options);
    EXPECT_EQ(r.epochs_run, 4);
    return Allocations() - before;
  };
  const long a = count(small);
  const long b = count(large);
  EXPECT_EQ(a, b) << "allocations grow with the number of samples";
  EXPECT_GT(a, 0);
}

}  // namespace
}  // namespace cubreach::anfis
