// Our exported .fis files, opened by fuzzylite 6.0's FisImporter, evaluate to our outputs to
// 1e-9 on random inputs (with fuzzylite's machEps set to 0: its default 1e-6 silently drops
// weakly firing rules).

#include <cmath>
#include <filesystem>
#include <memory>
#include <random>

#include <fl/Headers.h>
#include <gtest/gtest.h>

#include "control/anfis/dataset.h"
#include "control/anfis/fis_io.h"
#include "control/anfis/structure.h"
#include "control/anfis/training.h"
#include "tests/anfis/test_models.h"
#include "tests/support/build_paths.h"

namespace cubreach::anfis {
namespace {

using testing::RandomInput;
using testing::RandomModel;

std::unique_ptr<fl::Engine> Import(const std::string& fis) {
  std::unique_ptr<fl::Engine> engine(fl::FisImporter().fromString(fis));
  std::string status;
  EXPECT_TRUE(engine->isReady(&status)) << status;
  for (std::size_t i = 0; i < engine->numberOfInputVariables(); ++i) {
    engine->getInputVariable(i)->setLockValueInRange(false);
  }
  engine->getOutputVariable(0)->setLockValueInRange(false);
  return engine;
}

double FlEvaluate(fl::Engine* engine, const std::vector<double>& x) {
  for (std::size_t j = 0; j < x.size(); ++j) engine->getInputVariable(j)->setValue(x[j]);
  engine->process();
  return engine->getOutputVariable(0)->getValue();
}

class FuzzyliteTest : public ::testing::Test {
 protected:
  void SetUp() override { fl::fuzzylite::setMachEps(0.0); }
  void TearDown() override { fl::fuzzylite::setMachEps(1e-6); }
};

TEST_F(FuzzyliteTest, ExportedModelsMatchOnRandomInputs) {
  std::mt19937_64 rng(2024);
  std::vector<Model> models;
  models.push_back(RandomModel(rng, 4, true, 2, 0, MfType::kGbell, false));  // Mackey–Glass shape
  models.push_back(RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false));  // forward model
  models.push_back(RandomModel(rng, 3, true, 3, 0, MfType::kGauss, true, Order::kZero));
  models.push_back(RandomModel(rng, 2, true, 4, 0, MfType::kGbell, true));
  int compared = 0;
  for (const Model& m : models) {
    const auto engine = Import(FormatFis(m));
    ASSERT_EQ(engine->numberOfInputVariables(), static_cast<std::size_t>(m.num_inputs()));
    ASSERT_EQ(engine->getRuleBlock(0)->numberOfRules(), static_cast<std::size_t>(m.num_rules()));
    Workspace ws(m);
    for (int k = 0; k < 300; ++k) {
      const auto x = RandomInput(rng, m.num_inputs(), -1.0, 1.0);
      const double ours = m.Evaluate(x, &ws);
      const double theirs = FlEvaluate(engine.get(), x);
      ASSERT_TRUE(std::isfinite(theirs));
      EXPECT_NEAR(ours, theirs, 1e-9 * std::max(1.0, std::fabs(ours)));
      ++compared;
    }
  }
  EXPECT_EQ(compared, 1200);
}

TEST_F(FuzzyliteTest, TrainedModelsMatch) {
  const std::filesystem::path src(CUBREACH_SOURCE_DIR);
  const Dataset train = LoadDataset(src / "tests/data/jang-mackey-glass/train.dat");
  TrainOptions options;
  options.epochs = 5;
  const Model grid = Train(GridPartition(train, {}), train, nullptr, options).train_model;
  ClusterOptions cluster;
  cluster.radii = {0.5};
  const Model clustered = Genfis2(train, cluster);
  for (const Model* m : {&grid, &clustered}) {
    const auto engine = Import(FormatFis(*m));
    Workspace ws(*m);
    for (int s = 0; s < train.num_samples(); s += 7) {
      const std::vector<double> x(train.input(s).begin(), train.input(s).end());
      EXPECT_NEAR(m->Evaluate(x, &ws), FlEvaluate(engine.get(), x), 1e-9);
    }
  }
}

TEST_F(FuzzyliteTest, MachEpsDefaultChangesJangsModel) {
  // The reference's gotcha, reproduced: RMSE 0.00148 with machEps 0, 0.00854 with 1e-6.
  const std::filesystem::path src(CUBREACH_SOURCE_DIR);
  const Model m = ReadFis(src / "tests/data/anfis/jang-mg-trained.fis");
  const Dataset train = LoadDataset(src / "tests/data/jang-mackey-glass/train.dat");
  const auto engine = Import(FormatFis(m));
  auto rmse = [&] {
    double sse = 0.0;
    for (int s = 0; s < train.num_samples(); ++s) {
      const std::vector<double> x(train.input(s).begin(), train.input(s).end());
      const double e = train.output(s) - FlEvaluate(engine.get(), x);
      sse += e * e;
    }
    return std::sqrt(sse / train.num_samples());
  };
  EXPECT_NEAR(rmse(), EvaluateRmse(m, train), 1e-12);
  fl::fuzzylite::setMachEps(1e-6);
  EXPECT_NEAR(rmse(), 0.00854, 5e-5);
}

}  // namespace
}  // namespace cubreach::anfis
