#pragma once

/// @file
/// The learned forward model (D3.5 §4): four ANFIS networks, one per image coordinate
/// (u_L, v_L, u_R, v_R), each with nine inputs (q0 … q5, px, py, pz): the six arm joints and a
/// marker's position in the hand frame. Evaluated at the five markers' positions it gives the
/// 20 image features of the hand and, from the networks' input gradients, the 20 × 6 image
/// Jacobian ∂s/∂q, analytically and without allocation (FeatureModel::Predict).
///
/// Life cycle:
///   - training (any non-real-time thread): TrainForwardModel(dataset, options) → bundle:
///     subtractive clustering initialises each network (genfis2), the hybrid rule trains it on
///     the babbling data with a held-out split by pose; progress comes through a callback;
///   - storage: SaveForwardModel / LoadForwardModel: one JSON file, written atomically, holding
///     the four networks, the set-up they are valid for (joint names, held joint, head pose,
///     camera sizes and intrinsics, marker positions) and the training report;
///   - use (real-time thread): ForwardModel::Predict;
///   - online adaptation (a supervisor thread): ForwardModelAdapter updates the consequents of
///     copies of the networks by recursive least squares with forgetting from each new visual
///     observation, and publishes them to the ForwardModel by pointer exchange; the real-time
///     thread picks the newest networks up at its next Predict, never waiting.
///
/// Typical use:
/// @code
///   // supervisor thread
///   BabblingDataset data = LoadBabblingDataset("babble.dat");
///   TrainForwardOptions opt;
///   opt.on_progress = [](const TrainProgress& p) { fmt::print("{}\n", p.Describe()); };
///   ForwardModelBundle bundle = TrainForwardModel(data, opt);
///   SaveForwardModel("model.json", bundle);
///   auto model = std::make_unique<ForwardModel>(std::move(bundle));  // or ForwardModel::Load
///   ForwardModelAdapter adapter(model.get());
///   // RT thread, every cycle:                    model->Predict(q, &s, &J);
///   // RT thread, on a new frame:                 adapter.Post(capture);
///   // supervisor, every few ms:                  adapter.Process();
/// @endcode

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <stop_token>
#include <string>
#include <string_view>
#include <vector>

#include "control/anfis/model.h"
#include "control/anfis/rls.h"
#include "control/dataset.h"
#include "control/feature_model.h"
#include "control/gaze/stereo_rig.h"
#include "kinematics/frames.h"
#include "rt/spsc_ring.h"

namespace cubreach::control {

/// The four outputs, in network order (= Feature order within a marker).
inline constexpr std::array<std::string_view, kFeaturesPerMarker> kOutputNames{
    "u_left", "v_left", "u_right", "v_right"};
/// Inputs per network: q0 … q5, px, py, pz.
inline constexpr int kNumModelInputs = kNumModelJoints + 3;

// ---------------------------------------------------------------------------------------------
// Bundle.

/// One network's training figures.
struct OutputReport {
  std::string name;         ///< u_left, v_left, u_right or v_right
  int rules{0};
  int train_samples{0};
  int check_samples{0};
  double initial_train_rmse_px{0.0};  ///< of the clustered model, before the hybrid epochs
  double train_rmse_px{0.0};  ///< of the chosen parameters
  double check_rmse_px{0.0};  ///< held-out, of the chosen parameters (0 without a split)
  double check_max_error_px{0.0};
  int epochs_run{0};
  int chosen_epoch{0};  ///< 0 = the clustered initial model was best
  std::vector<double> train_curve;  ///< RMSE per epoch
  std::vector<double> check_curve;
  double seconds{0.0};
};

/// How a bundle was trained.
struct TrainingReport {
  std::string created_utc;
  std::string data_source;
  std::string data_hash;  ///< BabblingDataset::Hash()
  int poses{0};
  int observations{0};
  int train_poses{0};
  int check_poses{0};
  // The options used.
  double radius{0.0};
  int epochs{0};
  double check_fraction{0.0};
  std::uint64_t seed{0};
  std::array<OutputReport, kFeaturesPerMarker> outputs{};
  double seconds{0.0};
  std::vector<std::string> notes;
  /// Largest held-out RMSE over the four outputs [px].
  double worst_check_rmse_px() const;
  /// A table for people.
  std::string ToText() const;
};

/// Everything a model file holds. Copyable and movable.
struct ForwardModelBundle {
  /// The set-up the model is valid for (joint names, held joint, head and torso pose, cameras,
  /// markers); `markers` has kNumMarkers entries.
  DatasetHeader setup;
  std::array<anfis::Model, kFeaturesPerMarker> networks;  ///< u_L, v_L, u_R, v_R
  TrainingReport report;

  /// Checks shapes: four networks of kNumModelInputs inputs, kNumMarkers markers. Throws
  /// std::invalid_argument.
  void Validate() const;
};

/// A model file that cannot be read: `what()` names the file and the place (FILE:LINE:COLUMN for
/// syntax errors, FILE: /json/pointer for a bad value).
class ForwardModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr std::string_view kForwardModelFormat = "cubreach-forward-model";
inline constexpr int kForwardModelFormatVersion = 1;

std::string ForwardModelToJson(const ForwardModelBundle& bundle);
/// Throws ForwardModelFileError.
ForwardModelBundle ForwardModelFromJson(std::string_view text, const std::string& source);
/// Writes atomically. Throws std::system_error.
void SaveForwardModel(const std::filesystem::path& path, const ForwardModelBundle& bundle);
/// Throws ForwardModelFileError.
ForwardModelBundle LoadForwardModel(const std::filesystem::path& path);

// ---------------------------------------------------------------------------------------------
// Training.

/// Where training is, passed to TrainForwardOptions::on_progress.
struct TrainProgress {
  enum class Stage { kSplitting, kClustering, kTraining, kEvaluating, kDone };
  Stage stage{Stage::kSplitting};
  int output{0};  ///< network 0 … 3 (kOutputNames)
  int epoch{0};   ///< in kTraining: 1-based epoch just finished
  int num_epochs{0};
  int rules{0};
  double train_rmse_px{0.0};
  std::optional<double> check_rmse_px;
  /// Overall fraction done, in [0, 1].
  double fraction{0.0};
  std::string Describe() const;
};

/// The training recipe. The defaults are the ones docs/forward-model.md justifies.
struct TrainForwardOptions {
  /// Subtractive clustering range of influence, in the unit hyperbox, for every input and the
  /// output (a smaller radius, more rules).
  double radius{0.85};
  /// Per dimension instead (9 inputs then the output); overrides radius when not empty.
  std::vector<double> radii;
  double squash{1.25};
  double accept{0.5};
  double reject{0.15};
  /// Hybrid-rule epochs (the parameters of the epoch with the lowest held-out error are kept).
  int epochs{40};
  double initial_step{0.01};
  double step_decrease{0.9};
  double step_increase{1.1};
  double ridge{1e-6};
  /// Fraction of the poses held out (all markers of a pose go to the same side), 0 for none.
  double check_fraction{0.2};
  std::uint64_t seed{1};
  /// At most this many rules per network: the radius is grown until clustering gives no more
  /// (bounds the cost of Predict and of RLS). 0 = no bound.
  int max_rules{60};
  /// Worker threads for clustering and training (≤ 0: all cores).
  int num_threads{0};
  std::function<void(const TrainProgress&)> on_progress;
  /// A stop ends the training between networks, clustering attempts and epochs; the bundle is
  /// then incomplete (its report's notes say where it stopped) and is not to be used.
  std::stop_token stop;
  /// The eyes' kinematics (not owned), needed when the dataset's head moved (version 2): each
  /// observation is carried into the reference view (control/gaze/view_transfer.h).
  const kinematics::IcubKinematics* eye_kinematics{nullptr};
};

/// The eyes of set-up `setup` (its torso, its left camera's intrinsics) at head posture `head`.
StereoRig EyesAt(const kinematics::IcubKinematics& kinematics, const DatasetHeader& setup,
                 const std::array<double, 6>& head);

/// The observations of `dataset` as seen from its reference view (setup head_rad): those of a
/// version-1 dataset unchanged; in a version-2 one, each observation taken at another head
/// posture and seen by both eyes is carried into the reference view, and one seen by one eye
/// only is dropped (`dropped` counts them). Not real-time.
std::vector<Observation> ReferenceViewObservations(const BabblingDataset& dataset,
                                                   const kinematics::IcubKinematics* kinematics,
                                                   int* dropped = nullptr);

/// Trains the four networks on `dataset` (which must have kNumMarkers markers). Callable from any
/// thread; progress is reported through options.on_progress on the calling thread. Throws
/// std::invalid_argument for a dataset that cannot train a model (too few observations for an
/// output, a joint that never moved) and anfis::AnfisError for bad options.
ForwardModelBundle TrainForwardModel(const BabblingDataset& dataset,
                                     const TrainForwardOptions& options = {});

/// Held-out style figures of `bundle` on `dataset`: RMSE per output [px] (NaN for an output with
/// no sample), in the images each observation was taken in (`kinematics` is needed when the
/// dataset's head moved). Not real-time.
std::array<double, kFeaturesPerMarker> EvaluateForwardModel(
    const ForwardModelBundle& bundle, const BabblingDataset& dataset,
    const kinematics::IcubKinematics* kinematics = nullptr);

// ---------------------------------------------------------------------------------------------
// The model at run time.

/// The four networks as one unit, swapped together.
struct NetworkSet {
  std::array<anfis::Model, kFeaturesPerMarker> networks;
  std::uint64_t version{0};  ///< 0 = as trained; +1 per published adaptation
};

/// Hands NetworkSets from one publishing thread to the real-time reader by pointer exchange (the
/// pattern of anfis::ModelSlot for four networks at once). The reader never allocates, frees,
/// locks or waits. Not copyable or movable.
class NetworkSlot {
 public:
  NetworkSlot() = default;
  ~NetworkSlot();
  NetworkSlot(const NetworkSlot&) = delete;
  NetworkSlot& operator=(const NetworkSlot&) = delete;
  /// Publisher: makes `set` the newest (frees sets the reader has retired). Not real-time.
  void Publish(std::unique_ptr<const NetworkSet> set);
  /// Reader (real-time): the newest published set (switching to it), or null before any.
  const NetworkSet* Acquire() noexcept;
  const NetworkSet* current() const noexcept { return current_; }

 private:
  void CollectRetired();
  std::atomic<const NetworkSet*> pending_{nullptr};
  const NetworkSet* current_{nullptr};
  rt::SpscRing<const NetworkSet*, 8> retired_;
  const NetworkSet* overflow_{nullptr};
};

/// The learned FeatureModel. Not copyable. Predict is real-time safe (one thread); the
/// networks it uses may be replaced by a ForwardModelAdapter on another thread.
class ForwardModel final : public FeatureModel {
 public:
  /// Validates the bundle (std::invalid_argument) and sizes the workspace.
  explicit ForwardModel(ForwardModelBundle bundle);
  /// Loads a model file (ForwardModelFileError).
  static std::unique_ptr<ForwardModel> Load(const std::filesystem::path& path);

  std::string_view name() const override { return "anfis-forward-model"; }

  /// s(q) for the kNumMarkers markers (FeatureIndex order) and, when `jacobian` is not null,
  /// ∂s/∂q from the networks' input gradients. Real-time safe: no allocation, lock or throw. A
  /// marker far from every rule (the model extrapolating) still gets the networks' output;
  /// check last_min_firing() when that matters. Non-finite q gives NaN features.
  void Predict(const JointVector& q, FeatureVector* features, FeatureJacobian* jacobian) override;

  /// Makes the model valid at every head posture: the networks predict in the reference view
  /// (setup().head_rad) and, after SetHead, Predict carries their output into the eyes at that
  /// posture through `kinematics` (control/gaze/view_transfer.h). Not real-time.
  void EnableHeadTransfer(const kinematics::IcubKinematics& kinematics);
  bool head_transfer() const { return eye_kinematics_.has_value(); }
  /// Real-time safe. Without EnableHeadTransfer, true only at the reference posture.
  bool SetHead(const std::array<double, 6>& head) noexcept override;

  /// One network at one input (q, p): the four outputs and, optionally, ∂/∂q (4 × 6).
  /// Real-time safe.
  void PredictPoint(const JointVector& q, const Eigen::Vector3d& p_hand,
                    Eigen::Vector4d* uv, Eigen::Matrix<double, 4, kNumModelJoints>* d_dq) noexcept;

  /// The smallest over outputs and markers of the largest rule firing strength at the last
  /// Predict: near 0 means q is outside what babbling covered.
  double last_min_firing() const { return last_min_firing_; }

  /// The bundle it was built from (the networks as trained; adapted ones are in current()).
  const ForwardModelBundle& bundle() const { return bundle_; }
  const DatasetHeader& setup() const { return bundle_.setup; }
  /// The networks Predict uses now (reader thread only).
  const NetworkSet& current() const { return *slot_.current(); }
  /// Where adapted networks are published (ForwardModelAdapter).
  NetworkSlot& slot() { return slot_; }

 private:
  ForwardModelBundle bundle_;
  NetworkSlot slot_;
  anfis::Workspace workspace_;
  std::array<Eigen::Vector3d, kNumMarkers> markers_;
  double last_min_firing_{0.0};
  /// The networks' output at one marker carried from the reference view into view_rig_ (NaN
  /// when it cannot be: behind an eye).
  void ToView(Eigen::Vector4d* uv, Eigen::Matrix<double, 4, kNumModelJoints>* d_dq) const noexcept;
  std::optional<kinematics::IcubKinematics> eye_kinematics_;
  StereoRig reference_rig_{};
  StereoRig view_rig_{};
  bool transfer_{false};  // the view differs from the reference
};

// ---------------------------------------------------------------------------------------------
// Online adaptation.

struct AdaptationOptions {
  /// RLS forgetting factor λ in (0, 1]: with 20 observations per frame (5 markers × 4 outputs
  /// spread over the four networks), 0.995 forgets a frame's weight by half in ~140 frames.
  double forgetting_factor{0.995};
  /// Start from the covariance the training data earned (S = (AᵀA + ridge I)⁻¹ over `prime`),
  /// else S = initial_covariance · I.
  double initial_covariance{1e3};
  /// The ridge is a prior on the consequents that the training data hardly determine: a small
  /// one (1e-3) lets a reach's local observations move them freely, and the model then fits the
  /// reach's poses but worsens elsewhere (AdaptationTest.OnlineRlsDoesAtLeastAsWellAs…: a fresh
  /// attempt after four 3.8 px with 1e-3, 2.1 px with 10, against 3.1 px for rebuilding).
  double prime_ridge{10.0};
  /// Forgetting is suspended while trace(S) is above this (covariance wind-up guard); 0 = off.
  double max_covariance_trace{1e6};
  /// Observations whose error exceeds this are treated as outliers (a mis-detection) and not
  /// learnt from [px].
  double outlier_px{25.0};
  /// Publish to the ForwardModel after this many updated frames (1 = after each).
  int publish_every{1};
};

/// What adaptation has done. Plain data.
struct AdaptationStats {
  std::int64_t frames{0};         ///< captures processed
  std::int64_t updates{0};        ///< scalar RLS updates (one per marker, eye and coordinate)
  std::int64_t outliers{0};
  std::int64_t rejected{0};       ///< RLS refused (no rule fires, non-finite)
  std::int64_t published{0};
  std::int64_t dropped{0};        ///< Posts refused because the queue was full
  std::int64_t other_view{0};     ///< captures from another head posture than the reference: skipped
  double mean_abs_error_px{0.0};  ///< of the last frame's observations, before its update
};

/// Online RLS adaptation of a ForwardModel's consequents (premises fixed). Not copyable.
///
/// Threads: Post() from the real-time thread (wait-free, no allocation: it copies the capture into
/// a ring); Process() and Update() from one supervisor thread, which owns the RLS state (the
/// covariance is P × P per network, P = rules · 10, too large to update inside a 1 kHz cycle)
/// and publishes updated networks through the model's NetworkSlot; the RT thread's next
/// Predict() uses them. The observation's errors are measured before its update, so
/// stats().mean_abs_error_px is an honest one-step-ahead prediction error.
class ForwardModelAdapter {
 public:
  static constexpr std::size_t kQueueCapacity = 64;

  /// Adapts `model` (not owned; must outlive the adapter). `prime` (optional) is the training
  /// data, to start RLS with the confidence it earned. Throws std::invalid_argument on bad
  /// options.
  ForwardModelAdapter(ForwardModel* model, const AdaptationOptions& options = {},
                      const BabblingDataset* prime = nullptr);
  ForwardModelAdapter(const ForwardModelAdapter&) = delete;
  ForwardModelAdapter& operator=(const ForwardModelAdapter&) = delete;

  /// Real-time: queues a capture (joint angles + the markers seen). False when the queue is
  /// full (counted in stats().dropped).
  bool Post(const Capture& capture) noexcept { return queue_.TryPush(capture); }

  /// Supervisor: processes every queued capture, then publishes if anything changed. Returns the
  /// number of captures processed.
  int Process();
  /// Supervisor: one capture now (without the queue); publishes per publish_every.
  void Update(const Capture& capture);
  /// Supervisor: publishes the current networks now.
  void Publish();

  /// The adapted networks (supervisor thread's copy).
  const NetworkSet& networks() const { return networks_; }
  AdaptationStats stats() const;
  const AdaptationOptions& options() const { return options_; }

 private:
  void Learn(const Capture& capture);

  ForwardModel* model_;
  AdaptationOptions options_;
  NetworkSet networks_;
  std::array<anfis::RlsAdapter, kFeaturesPerMarker> rls_;
  anfis::Workspace workspace_;
  std::array<Eigen::Vector3d, kNumMarkers> markers_;
  rt::SpscRing<Capture, kQueueCapacity> queue_;
  AdaptationStats stats_;
  int unpublished_{0};
};

}  // namespace cubreach::control
