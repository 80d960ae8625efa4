#include "apps/cubreachd/model_store.h"

#include <pthread.h>

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/common/demo_config.h"
#include "control/gaze/hand_pose.h"

namespace cubreach::daemon {

StartModel LoadStartModel(const app::ModelConfig& model) {
  StartModel start;
  for (const std::filesystem::path& file : {model.adapted_file, model.file}) {
    if (file.empty() || !std::filesystem::exists(file)) continue;
    start.model = control::ForwardModel::Load(file);
    start.source = file.string();
    break;
  }
  return start;
}

ModelStore::ModelStore(const app::DaemonConfig& config, control::Controller* controller,
                       StartModel start, std::unique_ptr<control::DatasetWriter> writer,
                       control::Babbler* babbler)
    : config_(config.model),
      hand_fit_max_rms_m_(config.controller.hand_fit_max_rms_m),
      controller_(controller),
      babbler_(babbler),
      writer_(std::move(writer)),
      model_source_(std::move(start.source)) {
  if ((writer_ == nullptr) != (babbler_ == nullptr)) {
    throw std::invalid_argument("ModelStore: a babbling dataset needs its babbler, and back");
  }
  if (start.model) InstallModel(std::move(start.model));
  models_at_start_ = models_installed_.load();
  if (writer_ != nullptr) {
    dataset_poses_.store(writer_->dataset().num_poses());
    next_pose_.store(writer_->next_pose());
  }
}

ModelStore::~ModelStore() {
  if (training_thread_.joinable()) {
    training_thread_.request_stop();
    training_thread_.join();
  }
  if (!adapters_.empty()) (void)adapters_.back()->Process();  // the frames still queued
  SaveAdapted();
}

void ModelStore::RequestTraining() {
  if (training_.load() != Training::kRunning) training_.store(Training::kRequested);
}

TrainingEnd ModelStore::TakeTrainingEnd() {
  const Training t = training_.load(std::memory_order_acquire);
  if (t != Training::kDone && t != Training::kFailed) return TrainingEnd::kNone;
  training_.store(Training::kIdle);
  return t == Training::kDone ? TrainingEnd::kDone : TrainingEnd::kFailed;
}

void ModelStore::Service() {
  if (config_.adapt_online) Adapt();
  WriteCaptures();
  StartTraining();
}

void ModelStore::WriteCaptures() {
  if (writer_ == nullptr) return;
  std::vector<control::Capture> batch;
  control::Capture capture;
  while (babbler_->TryPopCapture(&capture)) batch.push_back(capture);
  if (batch.empty()) return;
  try {
    writer_->Append(batch);
    poses_written_.fetch_add(static_cast<std::int64_t>(batch.size()));
  } catch (const std::exception& e) {
    // The file keeps what it had; the captures are lost, and status says so.
    dataset_errors_.fetch_add(1);
    spdlog::error("cubreachd: babbling dataset {}: {}", writer_->path().string(), e.what());
  }
  dataset_poses_.store(writer_->dataset().num_poses(), std::memory_order_release);
  next_pose_.store(writer_->next_pose(), std::memory_order_release);
}

void ModelStore::StartTraining() {
  if (training_.load() != Training::kRequested) return;
  if (training_thread_.joinable()) training_thread_.join();  // the previous, finished one
  Training expected = Training::kRequested;
  if (writer_ == nullptr || writer_->dataset().num_poses() == 0) {
    const std::lock_guard lock(info_mutex_);
    training_error_ = "no babbling dataset";
    training_.store(Training::kFailed);
  } else if (training_.compare_exchange_strong(expected, Training::kRunning)) {
    training_thread_ =
        std::jthread([this, dataset = writer_->dataset()](std::stop_token stop) mutable {
          Train(std::move(dataset), stop);
        });
  }
}

void ModelStore::Train(control::BabblingDataset dataset, std::stop_token stop) {
  pthread_setname_np(pthread_self(), "cubreachd-train");
  try {
    control::TrainForwardOptions options = demo::TrainOptionsFrom(config_.training);
    options.eye_kinematics =
        &controller_->kinematics();  // for a dataset babbled with the head moving
    // One core stays with the loop and vision.
    options.num_threads = 1;
    options.stop = stop;
    const std::size_t observed = dataset.observations().size();
    const int located = AddLocatedMarkers(&dataset);
    spdlog::info(
        "cubreachd: training on {} poses ({} observations, {} more located from the "
        "hand's fit)",
        dataset.num_poses(), observed, located);
    control::ForwardModelBundle bundle = control::TrainForwardModel(dataset, options);
    if (stop.stop_requested()) {
      // The daemon stops: a model trained part of the way is neither saved nor used.
      spdlog::warn("cubreachd: training stopped (the daemon stops); {} is unchanged",
                   config_.file.string());
      training_.store(Training::kFailed);
      return;
    }
    if (!config_.file.empty()) control::SaveForwardModel(config_.file, bundle);
    const std::string report = bundle.report.ToText();
    spdlog::info(
        "cubreachd: training done, worst held-out RMSE {:.2f} px{}",
        bundle.report.worst_check_rmse_px(),
        config_.file.empty() ? " (model.file empty: not saved)" : " -> " + config_.file.string());
    InstallModel(std::make_unique<control::ForwardModel>(std::move(bundle)));
    {
      const std::lock_guard lock(info_mutex_);
      training_report_ = report;
      training_error_.clear();
    }
    training_.store(Training::kDone);
  } catch (const std::exception& e) {
    spdlog::error("cubreachd: training failed: {}", e.what());
    {
      const std::lock_guard lock(info_mutex_);
      training_error_ = e.what();
    }
    training_.store(Training::kFailed);
  }
}

void ModelStore::InstallModel(std::unique_ptr<control::ForwardModel> model) {
  // Valid at every head posture (controller.reach_head: current).
  model->EnableHeadTransfer(controller_->kinematics());
  controller_->SetModel(model.get());
  model_check_rmse_px_.store(model->bundle().report.worst_check_rmse_px());
  const std::lock_guard lock(models_mutex_);
  models_.push_back(std::move(model));
  models_installed_.fetch_add(1);
  model_ready_.store(true, std::memory_order_release);
}

std::unique_ptr<control::ForwardModel> ModelStore::PlanningCopy() const {
  const std::lock_guard lock(models_mutex_);
  if (models_.empty()) return nullptr;
  return std::make_unique<control::ForwardModel>(models_.back()->bundle());
}

int ModelStore::AddLocatedMarkers(control::BabblingDataset* dataset) const {
  if (!config_.locate_unseen_markers) return 0;
  return control::AddLocatedMarkers(controller_->fixed_rig(), hand_fit_max_rms_m_, dataset,
                                    &controller_->kinematics());
}

void ModelStore::Adapt() {
  const int installed = models_installed_.load(std::memory_order_acquire);
  if (installed != adapted_model_) {
    control::ForwardModel* newest = nullptr;
    {
      const std::lock_guard lock(models_mutex_);
      newest = models_.back().get();
    }
    // Primed with the data `train` trains on: RLS starts with the confidence it earned.
    const auto t0 = std::chrono::steady_clock::now();
    std::optional<control::BabblingDataset> prime;
    if (writer_ != nullptr && writer_->dataset().num_poses() > 0) {
      prime.emplace(writer_->dataset());
      (void)AddLocatedMarkers(&*prime);
    }
    adapters_.push_back(std::make_unique<control::ForwardModelAdapter>(
        newest, control::AdaptationOptions{}, prime ? &*prime : nullptr));
    controller_->AttachAdapter(adapters_.back().get());
    adapted_model_ = installed;
    adapted_saved_version_ = adapters_.back()->networks().version;
    if (installed > models_at_start_ && !config_.adapted_file.empty()) {
      // Trained here: the adaptation of the model before it no longer applies.
      std::error_code ignored;
      if (std::filesystem::remove(config_.adapted_file, ignored)) {
        spdlog::info("cubreachd: {} removed (a new model was trained)",
                     config_.adapted_file.string());
      }
    }
    spdlog::info(
        "cubreachd: online adaptation of model {} ({}, {:.0f} ms)", installed,
        prime ? fmt::format("primed with {} poses", prime->num_poses())
              : std::string("not primed: no dataset"),
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  if (adapters_.empty()) return;
  if (adapters_.back()->Process() > 0) {
    const std::lock_guard lock(info_mutex_);
    adaptation_ = adapters_.back()->stats();
  }
  if (std::chrono::steady_clock::now() - adapted_saved_at_ >= std::chrono::seconds(10)) {
    SaveAdapted();
  }
}

void ModelStore::SaveAdapted() {
  if (config_.adapted_file.empty() || adapters_.empty() ||
      adapted_model_ != models_installed_.load(std::memory_order_acquire)) {
    return;  // none, or a newer model waits for its adapter (the next Adapt)
  }
  const control::NetworkSet& adapted = adapters_.back()->networks();
  if (adapted.version == adapted_saved_version_) return;
  control::ForwardModelBundle bundle;
  {
    const std::lock_guard lock(models_mutex_);
    bundle = models_.back()->bundle();
  }
  bundle.networks = adapted.networks;
  try {
    control::SaveForwardModel(config_.adapted_file, bundle);
    adapted_saved_version_ = adapted.version;
    adapted_saves_.fetch_add(1);
    spdlog::info("cubreachd: adapted model (version {}) -> {}", adapted.version,
                 config_.adapted_file.string());
  } catch (const std::exception& e) {
    adapted_save_errors_.fetch_add(1);
    spdlog::error("cubreachd: adapted model not saved: {}", e.what());
  }
  adapted_saved_at_ = std::chrono::steady_clock::now();
}

nlohmann::json ModelStore::Info() const {
  nlohmann::json model = nullptr;
  if (has_model()) {
    const bool trained_here = models_installed_.load() > models_at_start_;
    model = {{"file", trained_here ? config_.file.string() : model_source_},
             {"worst_check_rmse_px", model_check_rmse_px_.load()},
             {"installed", models_installed_.load()},
             {"adapted_file", config_.adapted_file.string()},
             {"adapted_saves", adapted_saves_.load()},
             {"adapted_save_errors", adapted_save_errors_.load()}};
  }
  nlohmann::json dataset = nullptr;
  if (babbler_ != nullptr) {
    const control::BabblerStats b = babbler_->stats();
    dataset = {
        {"file", config_.dataset.string()},
        {"poses", dataset_poses_.load()},
        {"next_pose", next_pose_.load()},
        {"captures_written", poses_written_.load()},
        {"write_errors", dataset_errors_.load()},
        {"babbling",
         {{"progress", babbler_->progress()},
          {"visited", b.poses_visited},
          {"captures", b.captures},
          {"skipped_out_of_view", b.skipped_out_of_view},
          {"skipped_unsafe", b.skipped_unsafe},
          {"empty", b.empty},
          {"unreached", b.unreached},
          {"timeouts", b.timeouts},
          {"contacts", b.contacts},
          {"last_contact", b.contacts > 0 ? nlohmann::json{{"joint", b.last_contact_joint},
                                                           {"error_deg", b.last_contact_error_deg}}
                                          : nlohmann::json(nullptr)}}}};
  }
  static constexpr const char* kTrainingNames[] = {"idle", "requested", "running", "done",
                                                   "failed"};
  nlohmann::json training = {{"state", kTrainingNames[static_cast<int>(training_.load())]}};
  nlohmann::json adaptation = {{"enabled", config_.adapt_online}};
  {
    const std::lock_guard lock(info_mutex_);
    if (!training_error_.empty()) training["error"] = training_error_;
    if (!training_report_.empty()) training["report"] = training_report_;
    const control::AdaptationStats& a = adaptation_;
    adaptation.update({{"frames", a.frames},
                       {"updates", a.updates},
                       {"outliers", a.outliers},
                       {"rejected", a.rejected},
                       {"published", a.published},
                       {"dropped", a.dropped},
                       {"mean_abs_error_px", a.mean_abs_error_px}});
  }
  return {{"model", std::move(model)},
          {"adaptation", std::move(adaptation)},
          {"dataset", std::move(dataset)},
          {"training", std::move(training)}};
}

}  // namespace cubreach::daemon
