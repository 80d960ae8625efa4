// The daemon's model store on its own (ModelStore): which model the daemon starts with, a
// training the loop asks for (run off the loop, the model installed in the controller and
// saved, its end reported once), a training without data, and a daemon stopping while it
// trains (nothing saved).

#include "apps/cubreachd/model_store.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <thread>

#include <gtest/gtest.h>

#include "hal/fake/fake_robot.h"
#include "kinematics/frames.h"
#include "tests/support/temp_dir.h"

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// A dataset whose poses lie on a smooth path through joint space and whose markers' image
// positions are smooth functions of the joints (what the store trains on needs no robot).
control::DatasetHeader Header() {
  control::DatasetHeader h;
  h.robot = "model store test";
  h.joint_names = {"q0", "q1", "q2", "q3", "q4", "q5"};
  for (int m = 0; m < control::kNumMarkers; ++m)
    h.markers.push_back(
        {"m" + std::to_string(m), {0.01 * m, 0.004 * (m % 3), 0.02 + 0.003 * (m % 2)}});
  return h;
}

control::Capture SmoothCapture(std::int64_t pose) {
  control::Capture c;
  c.pose = pose;
  c.num_markers = control::kNumMarkers;
  for (std::size_t j = 0; j < c.q.size(); ++j)
    c.q[j] =
        0.3 * std::sin(static_cast<double>(pose) / 400.0 * (1.0 + 0.3 * static_cast<double>(j)));
  for (std::size_t m = 0; m < static_cast<std::size_t>(control::kNumMarkers); ++m) {
    for (std::size_t e = 0; e < 2; ++e) {
      const double offset = 10.0 * static_cast<double>(m) + 5.0 * static_cast<double>(e);
      c.markers[m].seen[e] = true;
      c.markers[m].u_px[e] = 160.0 + offset + 80.0 * c.q[0] - 40.0 * c.q[2] * c.q[1];
      c.markers[m].v_px[e] = 120.0 - offset + 60.0 * c.q[1] + 30.0 * c.q[3];
    }
  }
  return c;
}

class ModelStoreTest : public ::testing::Test {
 protected:
  ModelStoreTest()
      : dir_(test_support::FreshTempDir(
            "model-store", ::testing::UnitTest::GetInstance()->current_test_info()->name())),
        robot_(hal::fake::FakeRobotOptions{
            {{"right_arm", {7, -3.0, 3.0, 1.0, 0.02}}, {"head", {6, -3.0, 3.0, 1.0, 0.02}}},
            false}) {
    config_.model.file = dir_ / "model.json";
    config_.model.dataset = dir_ / "babbling.dat";
    config_.model.adapt_online = false;
    config_.model.locate_unseen_markers = false;
    config_.model.training.epochs = 2;
    config_.model.training.max_rules = 8;
    config_.model.training.radius = 0.8;
    controller_ = std::make_unique<control::Controller>(
        control::ControllerConfig{}, kinematics::IcubKinematics{}, hal::CameraIntrinsics{},
        robot_.joint_group("right_arm"), robot_.joint_group("head"));
  }

  // The store with a babbling dataset of `poses` poses already on disk.
  std::unique_ptr<ModelStore> StoreWithDataset(int poses) {
    auto writer = std::make_unique<control::DatasetWriter>(config_.model.dataset, Header());
    for (int i = 0; i < poses; ++i) writer->Append(SmoothCapture(i));
    babbler_ = std::make_unique<control::Babbler>(control::BabblingConfig{},
                                                  robot_.joint_group("right_arm")->limits());
    return std::make_unique<ModelStore>(config_, controller_.get(), LoadStartModel(config_.model),
                                        std::move(writer), babbler_.get());
  }

  // Services `store` (as the daemon's service thread does) until the training asked for ends.
  static TrainingEnd ServiceUntilTrainingEnds(ModelStore* store) {
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (std::chrono::steady_clock::now() < deadline) {
      store->Service();
      const TrainingEnd end = store->TakeTrainingEnd();
      if (end != TrainingEnd::kNone) return end;
      std::this_thread::sleep_for(5ms);
    }
    return TrainingEnd::kNone;
  }

  fs::path dir_;
  app::DaemonConfig config_;
  hal::fake::FakeRobot robot_;
  std::unique_ptr<control::Controller> controller_;
  std::unique_ptr<control::Babbler> babbler_;
};

TEST_F(ModelStoreTest, ATrainingAskedForInstallsTheModelInTheControllerSavesItAndEndsOnce) {
  const std::unique_ptr<ModelStore> store = StoreWithDataset(300);
  EXPECT_TRUE(store->has_dataset());
  EXPECT_EQ(store->next_pose(), 300);
  EXPECT_FALSE(store->has_model());
  EXPECT_EQ(controller_->model(), nullptr);

  store->RequestTraining();
  EXPECT_EQ(store->TakeTrainingEnd(), TrainingEnd::kNone);  // Service has not started it
  ASSERT_EQ(ServiceUntilTrainingEnds(store.get()), TrainingEnd::kDone)
      << store->Info()["training"].dump();
  EXPECT_EQ(store->TakeTrainingEnd(), TrainingEnd::kNone);  // reported once
  EXPECT_TRUE(store->has_model());
  EXPECT_NE(controller_->model(), nullptr);

  // What was saved is the model the controller got: it predicts the same features.
  ASSERT_TRUE(fs::exists(config_.model.file));
  const std::unique_ptr<control::ForwardModel> saved =
      control::ForwardModel::Load(config_.model.file);
  const control::JointVector q = control::JointVector::Constant(0.1);
  control::FeatureVector from_file, from_controller;
  saved->Predict(q, &from_file, nullptr);
  controller_->model()->Predict(q, &from_controller, nullptr);
  EXPECT_TRUE(from_file.allFinite());
  EXPECT_LT((from_file - from_controller).cwiseAbs().maxCoeff(), 1e-9);

  const nlohmann::json info = store->Info();
  EXPECT_EQ(info["training"]["state"], "idle");
  EXPECT_EQ(info["model"]["file"], config_.model.file.string());
  EXPECT_EQ(info["model"]["installed"], 1);
  EXPECT_EQ(info["dataset"]["poses"], 300);
}

TEST_F(ModelStoreTest, WithoutADatasetATrainingFailsAtOnceSayingWhy) {
  ModelStore store(config_, controller_.get(), LoadStartModel(config_.model), nullptr, nullptr);
  EXPECT_FALSE(store.has_dataset());
  store.RequestTraining();
  store.Service();
  EXPECT_EQ(store.TakeTrainingEnd(), TrainingEnd::kFailed);
  EXPECT_EQ(store.Info()["training"]["error"], "no babbling dataset");
  EXPECT_TRUE(store.Info()["dataset"].is_null());
  EXPECT_FALSE(fs::exists(config_.model.file));
}

TEST_F(ModelStoreTest, TheDaemonStartsWithTheAdaptedModelWhenThereIsOneElseTheTrainedOne) {
  EXPECT_EQ(LoadStartModel(config_.model).model, nullptr);  // neither file exists
  {
    const std::unique_ptr<ModelStore> store = StoreWithDataset(300);
    store->RequestTraining();
    ASSERT_EQ(ServiceUntilTrainingEnds(store.get()), TrainingEnd::kDone);
  }
  StartModel trained = LoadStartModel(config_.model);
  ASSERT_NE(trained.model, nullptr);
  EXPECT_EQ(trained.source, config_.model.file.string());

  config_.model.adapted_file = dir_ / "adapted.json";
  fs::copy_file(config_.model.file, config_.model.adapted_file);
  ModelStore store(config_, controller_.get(), LoadStartModel(config_.model), nullptr, nullptr);
  EXPECT_EQ(store.model_source(), config_.model.adapted_file.string());
  EXPECT_TRUE(store.has_model());
  EXPECT_NE(controller_->model(), nullptr);
  EXPECT_EQ(store.Info()["model"]["file"], config_.model.adapted_file.string());
}

TEST_F(ModelStoreTest, ADaemonStoppingWhileItTrainsSavesNothing) {
  config_.model.training.epochs = 1000000;  // ends only when stopped
  std::unique_ptr<ModelStore> store = StoreWithDataset(300);
  store->RequestTraining();
  store->Service();  // starts the training thread
  ASSERT_EQ(store->Info()["training"]["state"], "running");
  store.reset();  // stops and joins it
  EXPECT_FALSE(fs::exists(config_.model.file));
}

}  // namespace
}  // namespace cubreach::daemon
