// TrainForwardModel: the held-out split by pose, then per output subtractive clustering (genfis2)
// and the hybrid rule (anfis::Train), keeping the parameters of the epoch with the lowest
// held-out error.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <set>
#include <unordered_set>

#include <fmt/format.h>

#include "control/anfis/model_file.h"
#include "control/anfis/structure.h"
#include "control/anfis/thread_pool.h"
#include "control/anfis/training.h"
#include "control/forward_model.h"
#include "control/gaze/view_transfer.h"

namespace cubreach::control {

namespace {

std::size_t Sz(int i) { return static_cast<std::size_t>(i); }
using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

void Fill(const Observation& o, std::array<double, kNumModelInputs>* x) {
  for (int j = 0; j < kNumModelJoints; ++j) (*x)[Sz(j)] = o.q[j];
  for (int k = 0; k < 3; ++k) (*x)[Sz(kNumModelJoints + k)] = o.p_hand_m[Sz(k)];
}

const char* StageName(TrainProgress::Stage s) {
  switch (s) {
    case TrainProgress::Stage::kSplitting: return "splitting";
    case TrainProgress::Stage::kClustering: return "clustering";
    case TrainProgress::Stage::kTraining: return "training";
    case TrainProgress::Stage::kEvaluating: return "evaluating";
    case TrainProgress::Stage::kDone: return "done";
  }
  return "?";
}

bool AtHead(const Observation& o, const std::array<double, 6>& head) {
  for (std::size_t i = 0; i < head.size(); ++i) {
    if (std::fabs(o.head[i] - head[i]) > 1e-9) return false;
  }
  return true;
}

}  // namespace

StereoRig EyesAt(const kinematics::IcubKinematics& kinematics, const DatasetHeader& setup,
                 const std::array<double, 6>& head) {
  return StereoRig::FromHead(kinematics, setup.torso_rad, head, setup.cameras.front().ToIntrinsics());
}

std::vector<Observation> ReferenceViewObservations(const BabblingDataset& dataset,
                                                   const kinematics::IcubKinematics* kinematics,
                                                   int* dropped) {
  const DatasetHeader& header = dataset.header();
  if (dropped != nullptr) *dropped = 0;
  if (!header.head_moves()) return dataset.observations();
  if (kinematics == nullptr) {
    throw std::invalid_argument(fmt::format(
        "{}: the head moved while babbling; the eyes' kinematics are needed to learn from it",
        dataset.source()));
  }
  const StereoRig reference = EyesAt(*kinematics, header, header.head_rad);
  std::vector<Observation> out;
  out.reserve(dataset.observations().size());
  for (const Observation& o : dataset.observations()) {
    if (AtHead(o, header.head_rad)) {
      out.push_back(o);
      continue;
    }
    StereoFeatures in_reference;
    if (!o.seen[0] || !o.seen[1] ||
        !TransferView(EyesAt(*kinematics, header, o.head), reference,
                      StereoFeatures(o.s[0], o.s[1], o.s[2], o.s[3]), &in_reference)) {
      if (dropped != nullptr) ++*dropped;
      continue;
    }
    Observation r = o;
    for (int f = 0; f < kFeaturesPerMarker; ++f) r.s[Sz(f)] = in_reference[f];
    r.head = header.head_rad;
    out.push_back(r);
  }
  return out;
}

std::string TrainProgress::Describe() const {
  std::string out = fmt::format("[{:3.0f} %] {}", 100.0 * fraction, StageName(stage));
  if (stage == Stage::kClustering || stage == Stage::kTraining || stage == Stage::kEvaluating) {
    out += fmt::format(" {}", kOutputNames[Sz(std::clamp(output, 0, kFeaturesPerMarker - 1))]);
  }
  if (rules > 0) out += fmt::format(", {} rules", rules);
  if (stage == Stage::kTraining) {
    out += fmt::format(", epoch {}/{}: train {:.3f} px", epoch, num_epochs, train_rmse_px);
    if (check_rmse_px) out += fmt::format(", held out {:.3f} px", *check_rmse_px);
  }
  return out;
}

ForwardModelBundle TrainForwardModel(const BabblingDataset& dataset,
                                     const TrainForwardOptions& options) {
  const auto start = Clock::now();
  const DatasetHeader& header = dataset.header();
  if (header.markers.size() != Sz(kNumMarkers)) {
    throw std::invalid_argument(fmt::format("{}: the forward model needs {} markers, the dataset has {}",
                                            dataset.source(), kNumMarkers, header.markers.size()));
  }
  if (!(options.check_fraction >= 0.0 && options.check_fraction < 1.0)) {
    throw std::invalid_argument(
        fmt::format("check_fraction must be in [0, 1), got {}", options.check_fraction));
  }
  if (options.epochs < 0) throw std::invalid_argument("epochs must be ≥ 0");
  if (!(options.radius > 0.0 && options.radius <= 1.0) && options.radii.empty()) {
    throw std::invalid_argument(fmt::format("radius must be in (0, 1], got {}", options.radius));
  }
  auto report = [&](TrainProgress::Stage stage, int output, int epoch, int rules, double train_rmse,
                    std::optional<double> check_rmse, double fraction_done) {
    if (!options.on_progress) return;
    TrainProgress p;
    p.stage = stage;
    p.output = output;
    p.epoch = epoch;
    p.num_epochs = options.epochs;
    p.rules = rules;
    p.train_rmse_px = train_rmse;
    p.check_rmse_px = check_rmse;
    p.fraction = fraction_done;
    options.on_progress(p);
  };
  report(TrainProgress::Stage::kSplitting, 0, 0, 0, 0.0, std::nullopt, 0.0);
  int one_eyed = 0;
  const std::vector<Observation> observations =
      ReferenceViewObservations(dataset, options.eye_kinematics, &one_eyed);

  // Split by pose: every marker of a held-out pose is held out, so that the held-out error
  // measures poses the model has not seen.
  std::vector<std::int64_t> poses;
  {
    std::set<std::int64_t> distinct;
    for (const Observation& o : observations) distinct.insert(o.pose);
    poses.assign(distinct.begin(), distinct.end());
  }
  std::mt19937_64 rng(options.seed);
  std::shuffle(poses.begin(), poses.end(), rng);
  const int num_check = static_cast<int>(std::floor(options.check_fraction * static_cast<double>(poses.size())));
  const std::unordered_set<std::int64_t> check_poses(poses.begin(), poses.begin() + num_check);

  ForwardModelBundle bundle;
  bundle.setup = header;
  TrainingReport& tr = bundle.report;
  tr.created_utc = anfis::UtcNowIso8601();
  tr.data_source = dataset.source();
  tr.data_hash = dataset.Hash();
  tr.poses = static_cast<int>(poses.size());
  tr.observations = static_cast<int>(dataset.observations().size());
  tr.check_poses = num_check;
  tr.train_poses = tr.poses - num_check;
  tr.radius = options.radii.empty() ? options.radius : options.radii.front();
  tr.epochs = options.epochs;
  tr.check_fraction = options.check_fraction;
  tr.seed = options.seed;
  if (header.head_moves()) {
    tr.notes.push_back(fmt::format(
        "the head moved: the networks predict in the reference view (head_rad), and their errors "
        "here are in it; {} observations seen by one eye away from it were not used",
        one_eyed));
  }

  anfis::ThreadPool pool(options.num_threads);
  // Progress weights: clustering ≈ 30 %, training ≈ 65 %, evaluating the rest of each output's time.
  auto fraction = [&](int output, double within) {
    return (output + within) / kFeaturesPerMarker;
  };

  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    const auto out_start = Clock::now();
    const int eye = f / 2;
    OutputReport& orep = tr.outputs[Sz(f)];
    orep.name = std::string(kOutputNames[Sz(f)]);
    if (options.stop.stop_requested()) {
      tr.notes.push_back("training stopped on request before " + orep.name);
      break;
    }
    anfis::Dataset train(kNumModelInputs, fmt::format("{} ({}, training)", dataset.source(), orep.name));
    anfis::Dataset check(kNumModelInputs, fmt::format("{} ({}, held out)", dataset.source(), orep.name));
    std::array<double, kNumModelInputs> x{};
    for (const Observation& o : observations) {
      if (!o.seen[Sz(eye)]) continue;
      Fill(o, &x);
      (check_poses.count(o.pose) != 0 ? check : train).Add(x, o.s[Sz(f)]);
    }
    orep.train_samples = train.num_samples();
    orep.check_samples = check.num_samples();
    if (train.num_samples() < 10 * kNumModelInputs) {
      throw std::invalid_argument(fmt::format(
          "{}: only {} training observations for {} (the {} eye); babble longer or keep the hand "
          "in view",
          dataset.source(), train.num_samples(), orep.name, eye == 0 ? "left" : "right"));
    }

    // Structure by subtractive clustering. The radius is grown while the rule count exceeds
    // max_rules (so that Predict and the RLS covariance stay bounded) or the parameters outnumber
    // the training samples.
    report(TrainProgress::Stage::kClustering, f, 0, 0, 0.0, std::nullopt, fraction(f, 0.0));
    anfis::ClusterOptions co;
    co.radii = options.radii.empty() ? std::vector<double>{options.radius} : options.radii;
    co.squash = options.squash;
    co.accept = options.accept;
    co.reject = options.reject;
    std::vector<std::string> warnings;
    anfis::Model initial;
    for (int attempt = 0;; ++attempt) {
      // Each attempt clusters and solves anew (seconds on a thousand poses): a stop ends it.
      if (attempt > 0 && options.stop.stop_requested()) break;
      warnings.clear();
      bool too_many = false;
      try {
        initial = anfis::Genfis2(train, co, &pool, &warnings);
        too_many = options.max_rules > 0 && initial.num_rules() > options.max_rules;
        // The hybrid rule needs at least as many samples as modifiable parameters.
        too_many = too_many || (options.epochs > 0 && initial.num_params() > train.num_samples());
      } catch (const anfis::AnfisError&) {
        // So many clusters that the consequents outnumber the samples: a larger radius will
        // find fewer; give up only when the radius cannot grow.
        if (attempt >= 30 || co.radii.front() >= 1.0) throw;
        too_many = true;
      }
      if (!too_many || attempt >= 30) break;
      bool grown = false;
      for (double& r : co.radii) {
        const double next = std::min(1.0, r * 1.15);
        grown = grown || next > r;
        r = next;
      }
      if (!grown) break;
    }
    initial.set_name(orep.name);
    for (const std::string& w : warnings) tr.notes.push_back(orep.name + ": " + w);
    if (co.radii.front() != tr.radius && f == 0) {
      tr.notes.push_back(fmt::format("radius grown to {:.3f} to keep at most {} rules",
                                     co.radii.front(), options.max_rules));
    }
    orep.rules = initial.num_rules();
    orep.initial_train_rmse_px = anfis::EvaluateRmse(initial, train, &pool);

    // Hybrid learning.
    anfis::Model chosen = initial;
    if (options.epochs > 0) {
      anfis::TrainOptions to;
      to.epochs = options.epochs;
      to.initial_step = options.initial_step;
      to.step_decrease = options.step_decrease;
      to.step_increase = options.step_increase;
      to.ridge = options.ridge;
      to.pool = &pool;
      to.stop = options.stop;
      to.on_epoch = [&](const anfis::EpochReport& e) {
        report(TrainProgress::Stage::kTraining, f, e.epoch, orep.rules, e.train_rmse, e.check_rmse,
               fraction(f, 0.3 + 0.65 * e.epoch / std::max(e.num_epochs, 1)));
      };
      anfis::TrainResult result =
          anfis::Train(initial, train, check.num_samples() > 0 ? &check : nullptr, to);
      for (const std::string& w : result.warnings) tr.notes.push_back(orep.name + ": " + w);
      orep.epochs_run = result.epochs_run;
      orep.train_curve = result.train_rmse;
      orep.check_curve = result.check_rmse;
      chosen = result.best();
      orep.chosen_epoch = result.check_model ? result.best_check_epoch : result.best_train_epoch;
      // The clustered model has least-squares consequents already; keep it if no epoch beat it
      // on the held-out data.
      if (check.num_samples() > 0) {
        const double initial_check = anfis::EvaluateRmse(initial, check, &pool);
        if (initial_check < result.best_check_rmse) {
          chosen = initial;
          orep.chosen_epoch = 0;
        }
      }
    }
    report(TrainProgress::Stage::kEvaluating, f, options.epochs, orep.rules, 0.0, std::nullopt,
           fraction(f, 0.98));
    chosen.set_name(orep.name);
    orep.train_rmse_px = anfis::EvaluateRmse(chosen, train, &pool);
    if (check.num_samples() > 0) {
      const std::vector<double> predicted = anfis::Predict(chosen, check, &pool);
      orep.check_rmse_px = anfis::Rmse(check, predicted);
      double worst = 0.0;
      for (int s = 0; s < check.num_samples(); ++s) {
        worst = std::max(worst, std::fabs(predicted[Sz(s)] - check.output(s)));
      }
      orep.check_max_error_px = worst;
    }
    // Informative input ranges: the training data's.
    bundle.networks[Sz(f)] = std::move(chosen);
    orep.seconds = Seconds(out_start);
    if (options.stop.stop_requested()) {
      tr.notes.push_back("training stopped on request after " + orep.name);
    }
  }
  tr.seconds = Seconds(start);
  report(TrainProgress::Stage::kDone, kFeaturesPerMarker - 1, options.epochs, 0, 0.0, std::nullopt,
         1.0);
  return bundle;
}

std::array<double, kFeaturesPerMarker> EvaluateForwardModel(
    const ForwardModelBundle& bundle, const BabblingDataset& dataset,
    const kinematics::IcubKinematics* kinematics) {
  ForwardModel model(bundle);
  if (dataset.header().head_moves()) {
    if (kinematics == nullptr) {
      throw std::invalid_argument(fmt::format(
          "{}: the head moved while babbling; the eyes' kinematics are needed to evaluate on it",
          dataset.source()));
    }
    model.EnableHeadTransfer(*kinematics);
  }
  std::array<double, kFeaturesPerMarker> sum{};
  std::array<int, kFeaturesPerMarker> count{};
  Eigen::Vector4d s;
  for (const Observation& o : dataset.observations()) {
    model.SetHead(o.head);
    model.PredictPoint(o.q, Eigen::Vector3d(o.p_hand_m[0], o.p_hand_m[1], o.p_hand_m[2]), &s,
                       nullptr);
    for (int f = 0; f < kFeaturesPerMarker; ++f) {
      if (!o.seen[Sz(f / 2)]) continue;
      const double e = s[f] - o.s[Sz(f)];
      sum[Sz(f)] += e * e;
      ++count[Sz(f)];
    }
  }
  std::array<double, kFeaturesPerMarker> rmse{};
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    rmse[Sz(f)] = count[Sz(f)] > 0 ? std::sqrt(sum[Sz(f)] / count[Sz(f)])
                                   : std::numeric_limits<double>::quiet_NaN();
  }
  return rmse;
}

}  // namespace cubreach::control
