#pragma once

/// @file
/// Jang's hybrid learning, exactly as the toolbox's `anfisOneEpoch1` / `anfisLearning` do it:
/// every epoch, consequents by least squares (the toolbox's sequential LSE restarted from
/// S = 10⁶·I, which equals the batch solution with a ridge of 10⁻⁶), the training RMSE measured
/// after that step, the best-model snapshots, the error goal, then one normalised gradient step
/// α ← α − k·g/‖g‖ on the premise parameters and the step-size rule.

#include <functional>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include "control/anfis/dataset.h"
#include "control/anfis/model.h"

namespace cubreach::anfis {

class ThreadPool;

/// One epoch's figures, passed to TrainOptions::on_epoch.
struct EpochReport {
  int epoch{0};  ///< 1-based
  int num_epochs{0};
  double train_rmse{0.0};
  std::optional<double> check_rmse;
  double step_size{0.0};  ///< the step used by this epoch's premise update
};

/// Options; the defaults are the toolbox's (`anfis.m`).
struct TrainOptions {
  int epochs{10};
  double error_goal{0.0};
  double initial_step{0.01};
  double step_decrease{0.9};
  double step_increase{1.1};
  /// Ridge of the consequent least squares: 1/S₀ of the toolbox's sequential LSE.
  double ridge{1e-6};
  /// Worker threads when `pool` is null (≤ 0: all cores).
  int num_threads{0};
  ThreadPool* pool{nullptr};
  /// Called after every epoch (from the calling thread).
  std::function<void(const EpochReport&)> on_epoch;
  /// Training stops after the current epoch when a stop is requested.
  std::stop_token stop;
};

/// Training outcome.
struct TrainResult {
  /// The parameters of the epoch with the lowest training RMSE (the toolbox's first output).
  Model train_model;
  /// With checking data: the parameters of the epoch with the lowest checking RMSE (the
  /// toolbox's `chkFis`).
  std::optional<Model> check_model;
  std::vector<double> train_rmse;  ///< per epoch run
  std::vector<double> check_rmse;  ///< per epoch run (empty without checking data)
  std::vector<double> step_sizes;  ///< per epoch run: the step used in that epoch
  int epochs_run{0};
  bool goal_reached{false};
  bool stopped{false};  ///< ended by a stop request
  double best_train_rmse{0.0};
  int best_train_epoch{0};  ///< 1-based
  double best_check_rmse{0.0};
  int best_check_epoch{0};
  /// Rank-deficient least-squares solves and similar remarks (each reported once).
  std::vector<std::string> warnings;

  /// The model to use: the lowest checking error one when checking data were given, else the
  /// lowest training error one.
  const Model& best() const { return check_model ? *check_model : train_model; }
};

/// Trains `initial` on `train` (and reports errors on `check` when not null). Throws
/// AnfisError on mismatched inputs, too few samples, a constant input column, bad options, or
/// a sample on which no rule fires.
TrainResult Train(const Model& initial, const Dataset& train, const Dataset* check,
                  const TrainOptions& options = {});

/// RMSE of `model` on `data` (NaN if some sample fires no rule), on all workers of `pool`.
double EvaluateRmse(const Model& model, const Dataset& data, ThreadPool* pool = nullptr);

/// The model's output for every sample (NaN where no rule fires).
std::vector<double> Predict(const Model& model, const Dataset& data, ThreadPool* pool = nullptr);

/// The step-size rule (`anfisUpdateStepSize`): given the training errors e[0..i] of 0-based
/// epoch i, updates `step` and the last-change epochs. Exposed for tests.
struct StepSizeRule {
  double decrease{0.9};
  double increase{1.1};
  int last_decrease{0};
  int last_increase{0};
  /// Returns the new step size.
  double Update(std::span<const double> errors, int i, double step);
};

}  // namespace cubreach::anfis
