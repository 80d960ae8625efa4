// Hybrid training on Jang's benchmark problems, and the toolbox's bookkeeping: step-size rule,
// reported errors, best-model snapshots, error goal, threads.

#include "control/anfis/training.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "control/anfis/least_squares.h"
#include "control/anfis/structure.h"
#include "control/anfis/thread_pool.h"
#include "tests/support/build_paths.h"

namespace cubreach::anfis {
namespace {

// The blocked normal equations against Eigen's AᵀA and Aᵀy: sizes that are not multiples of
// the kernel's tiles, several block flushes, rows left pending at Flush, and a merge.
TEST(NormalEquations, MatchAPlainGramAndRightHandSide) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (const auto [params, rows, block] :
       {std::array<int, 3>{1, 3, 64}, {5, 70, 16}, {13, 130, 64}, {30, 1000, 64}, {301, 200, 33}}) {
    Eigen::MatrixXd a(rows, params);
    Eigen::VectorXd y(rows);
    for (int r = 0; r < rows; ++r) {
      y[r] = normal(rng);
      for (int c = 0; c < params; ++c) a(r, c) = normal(rng);
    }
    NormalEquations first(params, block), second(params, block);
    for (int r = 0; r < rows; ++r) {
      NormalEquations& eq = r % 3 == 0 ? second : first;
      double* row = eq.NextRow(y[r]);
      for (int c = 0; c < params; ++c) row[c] = a(r, c);
    }
    first.Flush();
    second.Flush();
    first.Merge(second);
    const Eigen::MatrixXd gram = a.transpose() * a;
    const Eigen::VectorXd rhs = a.transpose() * y;
    const double scale = gram.cwiseAbs().maxCoeff();
    EXPECT_LE((first.Gram() - gram).cwiseAbs().maxCoeff(), 1e-12 * scale)
        << params << " parameters, " << rows << " rows";
    EXPECT_LE((first.rhs() - rhs).cwiseAbs().maxCoeff(), 1e-12 * rhs.cwiseAbs().maxCoeff())
        << params << " parameters, " << rows << " rows";
    first.Clear();
    EXPECT_EQ(first.Gram().cwiseAbs().maxCoeff(), 0.0);
  }
}

double Sinc(double u) {
  return u == 0.0 ? 1.0 : std::sin(u) / u;
}

// Jang's example 1: z = sinc(x)·sinc(y) on the 11 × 11 grid of step 2 over [−10, 10]².
Dataset SincData() {
  Dataset d(2, "sinc");
  for (int i = 0; i <= 10; ++i) {
    for (int k = 0; k <= 10; ++k) {
      const double x = -10.0 + 2.0 * i;
      const double y = -10.0 + 2.0 * k;
      d.Add(std::vector<double>{x, y}, Sinc(x) * Sinc(y));
    }
  }
  return d;
}

// Jang's example 2: (1 + x^0.5 + y^−1 + z^−1.5)².
double ThreeInput(double x, double y, double z) {
  const double v = 1.0 + std::sqrt(x) + 1.0 / y + std::pow(z, -1.5);
  return v * v;
}
Dataset ThreeInputData(double start, double stop, const std::string& name) {
  Dataset d(3, name);
  for (double x = start; x <= stop + 1e-9; x += 1.0) {
    for (double y = start; y <= stop + 1e-9; y += 1.0) {
      for (double z = start; z <= stop + 1e-9; z += 1.0) {
        d.Add(std::vector<double>{x, y, z}, ThreeInput(x, y, z));
      }
    }
  }
  return d;
}

Dataset MackeyGlass(const char* file) {
  return LoadDataset(
      std::filesystem::path(CUBREACH_SOURCE_DIR) / "tests/data/jang-mackey-glass" / file, 4);
}

TEST(AnfisStepSize, FollowsTheToolboxRule) {
  // Four consecutive reductions: increase at i = 4 (reported "after epoch 5"), then not again
  // before i = 8.
  StepSizeRule rule{0.9, 1.1, 0, 0};
  std::vector<double> e{10, 9, 8, 7, 6, 5, 4, 3, 2, 1};
  double k = 0.01;
  std::vector<double> ks;
  for (int i = 0; i < 10; ++i) {
    k = rule.Update(e, i, k);
    ks.push_back(k);
  }
  EXPECT_DOUBLE_EQ(ks[3], 0.01);
  EXPECT_DOUBLE_EQ(ks[4], 0.011);
  EXPECT_DOUBLE_EQ(ks[7], 0.011);
  EXPECT_DOUBLE_EQ(ks[8], 0.011 * 1.1);
  // Two "up then down" pairs: e[i] < e[i−1] > e[i−2] < e[i−3] > e[i−4].
  StepSizeRule dec{0.9, 1.1, 0, 0};
  std::vector<double> z{5, 4, 4.5, 3, 3.5, 2};
  double s = 1.0;
  for (int i = 0; i < 6; ++i) s = dec.Update(z, i, s);
  EXPECT_DOUBLE_EQ(s, 0.9);
  EXPECT_EQ(dec.last_decrease, 5);
  // Equal errors are neither an increase nor a reduction.
  StepSizeRule flat{0.9, 1.1, 0, 0};
  std::vector<double> f(8, 1.0);
  double t = 1.0;
  for (int i = 0; i < 8; ++i) t = flat.Update(f, i, t);
  EXPECT_EQ(t, 1.0);
}

TEST(AnfisTraining, SincExampleReachesSmallError) {
  const Dataset data = SincData();
  ASSERT_EQ(data.num_samples(), 121);
  GridOptions grid;
  grid.num_mfs = {4};
  const Model initial = GridPartition(data, grid);
  EXPECT_EQ(initial.num_rules(), 16);
  EXPECT_EQ(initial.num_params(), 72);
  TrainOptions options;
  options.epochs = 500;
  options.initial_step = 0.05;
  const TrainResult r = Train(initial, data, nullptr, options);
  std::printf("sinc: RMSE epoch 1 %.5f, best %.5f at epoch %d\n", r.train_rmse.front(),
              r.best_train_rmse, r.best_train_epoch);
  EXPECT_LT(r.best_train_rmse, 0.1 * r.train_rmse.front());
  EXPECT_LT(r.best_train_rmse, 0.01);
  // The returned model reproduces the reported error.
  EXPECT_NEAR(EvaluateRmse(r.train_model, data), r.best_train_rmse, 1e-9);
}

TEST(AnfisTraining, ThreeInputExampleApe) {
  const Dataset train = ThreeInputData(1.0, 6.0, "three-input training");
  const Dataset check = ThreeInputData(1.5, 5.5, "three-input checking");
  ASSERT_EQ(train.num_samples(), 216);
  ASSERT_EQ(check.num_samples(), 125);
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(train, grid);
  EXPECT_EQ(initial.num_params(), 50);
  TrainOptions options;
  options.epochs = 200;
  options.initial_step = 0.1;
  const TrainResult r = Train(initial, train, &check, options);
  const double ape_trn = Ape(train, Predict(r.train_model, train));
  const double ape_chk = Ape(check, Predict(r.train_model, check));
  std::printf("three-input: APE train %.4f %%, check %.4f %%\n", ape_trn, ape_chk);
  EXPECT_LT(ape_trn, 0.5);
  EXPECT_LT(ape_chk, 2.0);
}

TEST(AnfisTraining, MackeyGlassReachesJangsErrors) {
  const Dataset train = MackeyGlass("train.dat");
  const Dataset check = MackeyGlass("check.dat");
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(train, grid);
  ASSERT_EQ(initial.num_rules(), 16);
  ASSERT_EQ(initial.num_params(), 104);
  TrainOptions options;
  options.epochs = 500;
  options.initial_step = 0.01;
  const TrainResult r = Train(initial, train, &check, options);
  const double trn = EvaluateRmse(r.best(), train);
  const double chk = EvaluateRmse(r.best(), check);
  std::printf(
      "Mackey-Glass: train RMSE %.6f, check RMSE %.6f (best check epoch %d); "
      "first epoch %.6f / %.6f\n",
      trn, chk, r.best_check_epoch, r.train_rmse.front(), r.check_rmse.front());
  EXPECT_LE(trn, 0.0020);
  EXPECT_LE(chk, 0.0020);
}

TEST(AnfisTraining, ReportsTheToolboxBookkeeping) {
  const Dataset train = MackeyGlass("train.dat");
  const Dataset check = MackeyGlass("check.dat");
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(train, grid);
  TrainOptions options;
  options.epochs = 30;
  std::vector<EpochReport> reports;
  options.on_epoch = [&](const EpochReport& e) { reports.push_back(e); };
  const TrainResult r = Train(initial, train, &check, options);
  ASSERT_EQ(r.epochs_run, 30);
  ASSERT_EQ(reports.size(), 30u);
  ASSERT_EQ(r.check_rmse.size(), 30u);
  // Step sizes follow the rule applied to the reported errors.
  StepSizeRule rule{0.9, 1.1, 0, 0};
  double k = 0.01;
  for (int i = 0; i < 30; ++i) {
    EXPECT_DOUBLE_EQ(r.step_sizes[static_cast<std::size_t>(i)], k) << "epoch " << i + 1;
    EXPECT_EQ(reports[static_cast<std::size_t>(i)].train_rmse,
              r.train_rmse[static_cast<std::size_t>(i)]);
    k = rule.Update(r.train_rmse, i, k);
  }
  // Snapshots are the minima of the reported errors, and reproduce them.
  const auto min_trn = std::min_element(r.train_rmse.begin(), r.train_rmse.end());
  const auto min_chk = std::min_element(r.check_rmse.begin(), r.check_rmse.end());
  EXPECT_EQ(r.best_train_rmse, *min_trn);
  EXPECT_EQ(r.best_train_epoch, 1 + (min_trn - r.train_rmse.begin()));
  EXPECT_EQ(r.best_check_epoch, 1 + (min_chk - r.check_rmse.begin()));
  ASSERT_TRUE(r.check_model.has_value());
  EXPECT_NEAR(EvaluateRmse(r.train_model, train), r.best_train_rmse, 1e-12);
  EXPECT_NEAR(EvaluateRmse(*r.check_model, check), r.best_check_rmse, 1e-12);
  EXPECT_EQ(&r.best(), &*r.check_model);
}

TEST(AnfisTraining, ErrorGoalStopsBeforeThePremiseUpdate) {
  const Dataset train = MackeyGlass("train.dat");
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(train, grid);
  TrainOptions options;
  options.epochs = 100;
  const TrainResult full = Train(initial, train, nullptr, options);
  options.error_goal = full.train_rmse[5];
  const TrainResult r = Train(initial, train, nullptr, options);
  EXPECT_TRUE(r.goal_reached);
  EXPECT_LE(r.epochs_run, 6);
  EXPECT_LE(r.best_train_rmse, options.error_goal);
  EXPECT_FALSE(full.goal_reached);
}

TEST(AnfisTraining, OneAndTwoThreadsAgree) {
  const Dataset train = MackeyGlass("train.dat");
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(train, grid);
  TrainOptions options;
  options.epochs = 20;
  options.num_threads = 1;
  const TrainResult one = Train(initial, train, nullptr, options);
  ThreadPool pool(2);
  options.pool = &pool;
  const TrainResult two = Train(initial, train, nullptr, options);
  ASSERT_EQ(one.train_rmse.size(), two.train_rmse.size());
  for (std::size_t i = 0; i < one.train_rmse.size(); ++i) {
    EXPECT_NEAR(one.train_rmse[i], two.train_rmse[i], 1e-9 * one.train_rmse[i]);
  }
}

TEST(AnfisTraining, ZeroOrderModelsTrain) {
  const Dataset data = SincData();
  GridOptions grid;
  grid.num_mfs = {5};
  grid.order = Order::kZero;
  const Model initial = GridPartition(data, grid);
  EXPECT_EQ(initial.num_consequent_params(), 25);
  TrainOptions options;
  options.epochs = 50;
  options.initial_step = 0.05;
  const TrainResult r = Train(initial, data, nullptr, options);
  EXPECT_EQ(r.train_model.order(), Order::kZero);
  EXPECT_LT(r.best_train_rmse, r.train_rmse.front());
  for (int i = 0; i < r.train_model.num_rules(); ++i) {
    for (int j = 0; j < 2; ++j)
      EXPECT_EQ(r.train_model.consequents()[static_cast<std::size_t>(3 * i + j)], 0.0);
  }
}

TEST(AnfisTraining, BadInputsAreClearErrors) {
  const Dataset data = SincData();
  GridOptions grid;
  grid.num_mfs = {4};
  const Model initial = GridPartition(data, grid);
  // Fewer samples than parameters (72).
  std::vector<int> few(60);
  for (int i = 0; i < 60; ++i) few[static_cast<std::size_t>(i)] = i;
  try {
    Train(initial, data.Subset(few, "few.dat"), nullptr, {});
    FAIL();
  } catch (const AnfisError& e) {
    EXPECT_NE(std::string(e.what()).find("few.dat: 60 samples are fewer than the model's 72"),
              std::string::npos)
        << e.what();
  }
  // A constant input column.
  Dataset flat(2, "flat.dat");
  for (int i = 0; i < 100; ++i) flat.Add(std::vector<double>{1.0 * i, 3.0}, 0.5 * i);
  try {
    GridPartition(flat, grid);
    FAIL();
  } catch (const AnfisError& e) {
    EXPECT_NE(std::string(e.what()).find("flat.dat: input column 2 is constant"), std::string::npos)
        << e.what();
  }
  // Mismatched inputs and bad options.
  EXPECT_THROW(Train(initial, ThreeInputData(1, 6, "x"), nullptr, {}), AnfisError);
  TrainOptions bad;
  bad.initial_step = -1;
  EXPECT_THROW(Train(initial, data, nullptr, bad), AnfisError);
  bad = {};
  bad.epochs = 0;
  EXPECT_THROW(Train(initial, data, nullptr, bad), AnfisError);
}

TEST(AnfisTraining, RankDeficientLeastSquaresIsRegularisedAndReported) {
  // Two identical input columns make the first-order regressor rank deficient.
  Dataset data(2, "collinear.dat");
  for (int i = 0; i < 200; ++i) {
    const double x = -1.0 + 0.01 * i;
    data.Add(std::vector<double>{x, x}, std::sin(2 * x));
  }
  GridOptions grid;
  grid.num_mfs = {2};
  const Model initial = GridPartition(data, grid);
  TrainOptions options;
  options.epochs = 5;
  const TrainResult r = Train(initial, data, nullptr, options);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings[0].find(
                "collinear.dat (epoch 1): the consequent least-squares problem is rank deficient"),
            std::string::npos)
      << r.warnings[0];
  EXPECT_TRUE(std::isfinite(r.best_train_rmse));
  EXPECT_LT(r.best_train_rmse, 0.1);
}

}  // namespace
}  // namespace cubreach::anfis
