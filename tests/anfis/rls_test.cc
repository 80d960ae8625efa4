// On-line adaptation of the consequents by recursive least squares with forgetting.

#include "control/anfis/rls.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "control/anfis/structure.h"
#include "control/anfis/training.h"

namespace cubreach::anfis {
namespace {

double Target(double a, double b) {
  return std::sin(2.0 * a) + 0.5 * a * b;
}

Dataset Samples(int n, std::uint64_t seed, double shift = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Dataset d(2, "samples");
  for (int i = 0; i < n; ++i) {
    const double a = u(rng);
    const double b = u(rng);
    d.Add(std::vector<double>{a, b}, Target(a, b) + shift);
  }
  return d;
}

TEST(AnfisRls, WithoutForgettingItIsTheToolboxLeastSquares) {
  const Dataset data = Samples(300, 1);
  GridOptions grid;
  grid.num_mfs = {3};
  Model rls_model = GridPartition(data, grid);
  Model batch = rls_model;
  RlsAdapter rls(rls_model, {1.0, 1e6, 0.0});
  Workspace ws(rls_model);
  for (int s = 0; s < data.num_samples(); ++s) {
    ASSERT_TRUE(rls.Update(&rls_model, data.input(s), data.output(s), &ws));
  }
  FitConsequents(&batch, data, nullptr, 1e-6);
  for (std::size_t p = 0; p < batch.consequents().size(); ++p) {
    EXPECT_NEAR(rls_model.consequents()[p], batch.consequents()[p],
                1e-5 * (1.0 + std::fabs(batch.consequents()[p])));
  }
  EXPECT_NEAR(EvaluateRmse(rls_model, data), EvaluateRmse(batch, data), 1e-8);
}

TEST(AnfisRls, ForgettingTracksAChangedTarget) {
  const Dataset train = Samples(400, 2);
  GridOptions grid;
  grid.num_mfs = {3};
  TrainOptions options;
  options.epochs = 20;
  Model model = Train(GridPartition(train, grid), train, nullptr, options).train_model;
  // The world moves: the same inputs now map 0.3 higher (e.g. a camera bumped).
  const Dataset moved = Samples(400, 3, 0.3);
  const double before = EvaluateRmse(model, moved);
  EXPECT_GT(before, 0.25);
  RlsAdapter rls(model, {0.98, 1e3, 1e8});
  rls.Prime(model, train);
  Workspace ws(model);
  const Dataset stream = Samples(600, 4, 0.3);
  for (int s = 0; s < stream.num_samples(); ++s) {
    ASSERT_TRUE(rls.Update(&model, stream.input(s), stream.output(s), &ws));
  }
  const double after = EvaluateRmse(model, moved);
  EXPECT_LT(after, 0.1 * before);
  EXPECT_TRUE(std::isfinite(rls.CovarianceTrace()));
  // S stays exactly symmetric.
  const auto s = rls.covariance();
  const int p = rls.num_params();
  for (int r = 0; r < p; ++r) {
    for (int c = 0; c < r; ++c) {
      EXPECT_EQ(s[static_cast<std::size_t>(r * p + c)], s[static_cast<std::size_t>(c * p + r)]);
    }
  }
}

TEST(AnfisRls, PrimedCovarianceKeepsTrainedConfidence) {
  const Dataset train = Samples(400, 5);
  GridOptions grid;
  grid.num_mfs = {3};
  Model model = GridPartition(train, grid);
  FitConsequents(&model, train);
  Model reset_model = model;
  Model primed_model = model;
  RlsAdapter reset(model, {1.0, 1e6, 0.0});
  RlsAdapter primed(model, {1.0, 1e6, 0.0});
  primed.Prime(model, train);
  EXPECT_LT(primed.CovarianceTrace(), reset.CovarianceTrace());
  // One outlier barely moves a primed model, but drags a reset one onto itself.
  Workspace ws(model);
  const std::vector<double> x{0.1, 0.2};
  ASSERT_TRUE(reset.Update(&reset_model, x, 10.0, &ws));
  ASSERT_TRUE(primed.Update(&primed_model, x, 10.0, &ws));
  EXPECT_LT(EvaluateRmse(primed_model, train), 0.1 * EvaluateRmse(reset_model, train));
}

TEST(AnfisRls, RejectsBadSamplesAndOptions) {
  const Dataset data = Samples(100, 6);
  Model model = GridPartition(data, {});
  RlsAdapter rls(model);
  Workspace ws(model);
  const std::vector<double> before(model.consequents().begin(), model.consequents().end());
  EXPECT_FALSE(rls.Update(&model, std::vector<double>{NAN, 0.0}, 1.0, &ws));
  EXPECT_FALSE(rls.Update(&model, std::vector<double>{0.0, 0.0}, NAN, &ws));
  EXPECT_FALSE(rls.Update(&model, std::vector<double>{0.0}, 1.0, &ws));
  EXPECT_EQ(before, std::vector<double>(model.consequents().begin(), model.consequents().end()));
  EXPECT_THROW(RlsAdapter(model, {0.0, 1e6, 0.0}), AnfisError);
  EXPECT_THROW(RlsAdapter(model, {1.5, 1e6, 0.0}), AnfisError);
  EXPECT_THROW(RlsAdapter(model, {0.9, -1.0, 0.0}), AnfisError);
}

}  // namespace
}  // namespace cubreach::anfis
