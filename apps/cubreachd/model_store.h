#pragma once

/// @file
/// The daemon's forward model and the data it is learnt from (ModelStore): the model loaded at
/// start, the babbling dataset that babbling's captures are written to, training in the
/// background when TRAINING asks for it, and the online adaptation of the installed model with
/// its persistence (model.adapted_file).
///
/// Threads: the loop's thread calls RequestTraining, TakeTrainingEnd, next_pose, has_model and
/// has_dataset (atomics only); one non-real-time thread calls Service (the dataset file, the
/// training start, the adapter); training runs on the store's own thread; Info is for the
/// socket's thread. Models and adapters reach the loop through the controller's handovers
/// (control::Controller::SetModel, AttachAdapter), babbling's captures through the babbler's
/// lock-free queue.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/dataset.h"
#include "control/forward_model.h"

namespace cubreach::daemon {

/// The model the daemon starts with: model.adapted_file (as adapted online last time), else
/// model.file (as trained), the first that exists; none when neither does.
struct StartModel {
  std::unique_ptr<control::ForwardModel> model;
  std::string source;  // the file it was loaded from; empty for none
};
/// Throws what control::ForwardModel::Load throws for a file that exists but cannot be used.
StartModel LoadStartModel(const app::ModelConfig& model);

/// How a training the loop asked for ended (TakeTrainingEnd).
enum class TrainingEnd : std::uint8_t { kNone, kDone, kFailed };

/// The forward model, its dataset, training and adaptation. Not copyable.
class ModelStore {
 public:
  /// Installs `start.model` (when there is one) in `controller`, which receives every model
  /// and adapter installed later too and must outlive the store. `writer`: the babbling
  /// dataset, null without one (model.dataset empty); `babbler`: whose captures Service
  /// writes to it (null exactly when `writer` is).
  ModelStore(const app::DaemonConfig& config, control::Controller* controller, StartModel start,
             std::unique_ptr<control::DatasetWriter> writer, control::Babbler* babbler);
  /// Stops a training that runs (which then saves nothing) and waits for it; adapts on the
  /// observations still queued and saves the adapted model.
  ~ModelStore();
  ModelStore(const ModelStore&) = delete;
  ModelStore& operator=(const ModelStore&) = delete;

  /// The non-real-time duties, called every few tens of milliseconds by one thread: writes
  /// babbling's captures to the dataset file, starts a training that was asked for, adapts the
  /// newest model online and saves it now and then.
  void Service();

  // The loop's thread (real-time safe).
  /// TRAINING began: Service starts a training (unless one runs).
  void RequestTraining();
  /// How the training asked for ended, once (kNone while it runs).
  TrainingEnd TakeTrainingEnd();
  /// The dataset index of babbling's next pose (a resumed dataset goes on from there).
  std::int64_t next_pose() const { return next_pose_.load(std::memory_order_acquire); }
  bool has_model() const { return model_ready_.load(std::memory_order_acquire); }
  bool has_dataset() const { return dataset_poses_.load(std::memory_order_acquire) > 0; }

  /// The file the model at start was loaded from; empty when there was none.
  const std::string& model_source() const { return model_source_; }
  /// A model of its own for a thread that plans (the newest installed, its networks as
  /// trained or as loaded; online adaptation is the loop's copy's), or null before any. Not
  /// real-time (it copies the networks); any thread but the loop's.
  std::unique_ptr<control::ForwardModel> PlanningCopy() const;

  /// `status`'s "model", "adaptation", "dataset" and "training" (the socket's thread).
  nlohmann::json Info() const;

 private:
  enum class Training : int { kIdle, kRequested, kRunning, kDone, kFailed };
  void Train(control::BabblingDataset dataset, std::stop_token stop);
  void InstallModel(std::unique_ptr<control::ForwardModel> model);
  /// Service: writes the captures babbling queued to the dataset file.
  void WriteCaptures();
  /// Service: starts the training TRAINING asked for.
  void StartTraining();
  /// Service: an adapter for a newly installed model, and the queued observations.
  void Adapt();
  /// Service (and the destructor): writes the newest adapter's networks to
  /// model.adapted_file when they changed since the last write.
  void SaveAdapted();
  /// What `train` trains on and the adapter is primed with: `dataset` plus the markers
  /// located where the eyes saw them not (model.locate_unseen_markers). Returns those added.
  int AddLocatedMarkers(control::BabblingDataset* dataset) const;

  const app::ModelConfig config_;
  const double hand_fit_max_rms_m_;  // controller.hand_fit_max_rms_m (AddLocatedMarkers)
  control::Controller* controller_;
  control::Babbler* babbler_;
  std::unique_ptr<control::DatasetWriter> writer_;  // the Service thread's
  std::string model_source_;

  // Models: every one installed stays alive until the end (the loop may still be using the
  // previous one for a cycle or two after a swap). The training thread's and the destructor's.
  // models_ (training thread ↔ Service ↔ PlanningCopy's; never the loop)
  mutable std::mutex models_mutex_;
  std::vector<std::unique_ptr<control::ForwardModel>> models_;
  std::atomic<bool> model_ready_{false};
  std::atomic<int> models_installed_{0};
  std::atomic<double> model_check_rmse_px_{0.0};
  int models_at_start_{0};  // installed by the constructor (a file loaded)

  // Online adaptation (model.adapt_online): the Service thread's. One adapter per installed
  // model, every one kept alive (the loop may post to the previous one for a cycle after a
  // swap); destroyed before the models they adapt.
  std::vector<std::unique_ptr<control::ForwardModelAdapter>> adapters_;
  int adapted_model_{0};                    // models_installed_ when the newest adapter was made
  control::AdaptationStats adaptation_{};   // a copy for Info, under info_mutex_
  std::uint64_t adapted_saved_version_{0};  // the networks' version last written
  std::chrono::steady_clock::time_point adapted_saved_at_{};
  std::atomic<std::uint64_t> adapted_saves_{0};
  std::atomic<std::uint64_t> adapted_save_errors_{0};

  // The dataset: Service ↔ the loop and the socket's thread.
  std::atomic<std::int64_t> dataset_poses_{0};
  std::atomic<std::int64_t> next_pose_{0};
  std::atomic<std::int64_t> poses_written_{0};
  std::atomic<std::uint64_t> dataset_errors_{0};

  // Training: the loop asks, Service starts, the training thread ends.
  std::atomic<Training> training_{Training::kIdle};
  std::jthread training_thread_;
  mutable std::mutex info_mutex_;  // training_error_, training_report_, adaptation_
                                   // (never the loop)
  std::string training_error_;
  std::string training_report_;
};

}  // namespace cubreach::daemon
