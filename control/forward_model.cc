#include "control/forward_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "control/gaze/view_transfer.h"

namespace cubreach::control {

namespace {
std::size_t Sz(int i) { return static_cast<std::size_t>(i); }

// A frame's head within this of the reference is taken as at the reference (the encoders'
// jitter; babbling holds the head within head_tolerance_deg = 0.3° of its start).
constexpr double kSameHeadRad = 0.3 * 3.14159265358979323846 / 180.0;

std::array<Eigen::Vector3d, kNumMarkers> MarkerPositions(const DatasetHeader& setup) {
  std::array<Eigen::Vector3d, kNumMarkers> p;
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& a = setup.markers[Sz(m)].p_hand_m;
    p[Sz(m)] = Eigen::Vector3d(a[0], a[1], a[2]);
  }
  return p;
}

anfis::Workspace WorkspaceFor(const std::array<anfis::Model, kFeaturesPerMarker>& networks) {
  int rules = 0;
  int mfs = 0;
  for (const anfis::Model& n : networks) {
    rules = std::max(rules, n.num_rules());
    mfs = std::max(mfs, n.num_mfs());
  }
  return anfis::Workspace(kNumModelInputs, rules, mfs);
}
}  // namespace

// ---------------------------------------------------------------------------------------------

void ForwardModelBundle::Validate() const {
  setup.Validate();
  if (setup.markers.size() != Sz(kNumMarkers)) {
    throw std::invalid_argument(fmt::format("forward model: expected {} markers, got {}",
                                            kNumMarkers, setup.markers.size()));
  }
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    const anfis::Model& n = networks[Sz(f)];
    if (n.num_inputs() != kNumModelInputs || n.num_rules() < 1) {
      throw std::invalid_argument(
          fmt::format("forward model: network {} has {} inputs and {} rules; expected {} inputs "
                      "and at least one rule",
                      kOutputNames[Sz(f)], n.num_inputs(), n.num_rules(), kNumModelInputs));
    }
  }
}

double TrainingReport::worst_check_rmse_px() const {
  double worst = 0.0;
  for (const OutputReport& o : outputs) worst = std::max(worst, o.check_rmse_px);
  return worst;
}

std::string TrainingReport::ToText() const {
  std::string out = fmt::format(
      "{} poses ({} train, {} held out), {} observations, radius {}, {} epochs, {:.1f} s\n", poses,
      train_poses, check_poses, observations, radius, epochs, seconds);
  out += fmt::format("  {:<8} {:>5} {:>7} {:>7} {:>10} {:>10} {:>10} {:>6}\n", "output", "rules",
                     "train", "check", "init [px]", "train [px]", "check [px]", "epoch");
  for (const OutputReport& o : outputs) {
    out += fmt::format("  {:<8} {:>5} {:>7} {:>7} {:>10.3f} {:>10.3f} {:>10.3f} {:>6}\n", o.name,
                       o.rules, o.train_samples, o.check_samples, o.initial_train_rmse_px,
                       o.train_rmse_px, o.check_rmse_px, o.chosen_epoch);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

NetworkSlot::~NetworkSlot() {
  CollectRetired();
  delete pending_.exchange(nullptr);
  delete current_;
  delete overflow_;
}

void NetworkSlot::CollectRetired() {
  const NetworkSet* s = nullptr;
  while (retired_.TryPop(&s)) delete s;
}

void NetworkSlot::Publish(std::unique_ptr<const NetworkSet> set) {
  CollectRetired();
  const NetworkSet* never_read = pending_.exchange(set.release(), std::memory_order_acq_rel);
  delete never_read;  // the reader never saw it
}

const NetworkSet* NetworkSlot::Acquire() noexcept {
  const NetworkSet* fresh = pending_.exchange(nullptr, std::memory_order_acq_rel);
  if (fresh != nullptr) {
    if (current_ != nullptr && !retired_.TryPush(current_)) {
      // Cannot happen with one publisher collecting before each Publish; keep, never free here.
      if (overflow_ == nullptr) overflow_ = current_;
    }
    current_ = fresh;
  }
  return current_;
}

// ---------------------------------------------------------------------------------------------

ForwardModel::ForwardModel(ForwardModelBundle bundle) : bundle_(std::move(bundle)) {
  bundle_.Validate();
  markers_ = MarkerPositions(bundle_.setup);
  workspace_ = WorkspaceFor(bundle_.networks);
  auto initial = std::make_unique<NetworkSet>();
  initial->networks = bundle_.networks;
  slot_.Publish(std::move(initial));
  slot_.Acquire();
}

std::unique_ptr<ForwardModel> ForwardModel::Load(const std::filesystem::path& path) {
  return std::make_unique<ForwardModel>(LoadForwardModel(path));
}

void ForwardModel::PredictPoint(const JointVector& q, const Eigen::Vector3d& p_hand,
                                Eigen::Vector4d* uv,
                                Eigen::Matrix<double, 4, kNumModelJoints>* d_dq) noexcept {
  const NetworkSet* set = slot_.Acquire();
  std::array<double, kNumModelInputs> x{};
  for (int j = 0; j < kNumModelJoints; ++j) x[Sz(j)] = q[j];
  for (int k = 0; k < 3; ++k) x[Sz(kNumModelJoints + k)] = p_hand[k];
  std::array<double, kNumModelJoints> g{};
  double min_firing = std::numeric_limits<double>::infinity();
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    const anfis::Model& net = set->networks[Sz(f)];
    if (d_dq != nullptr) {
      (*uv)[f] = net.EvaluateWithGradient(x, g, &workspace_);
      for (int j = 0; j < kNumModelJoints; ++j) (*d_dq)(f, j) = g[Sz(j)];
    } else {
      (*uv)[f] = net.Evaluate(x, &workspace_);
    }
    min_firing = std::min(min_firing, workspace_.max_firing_strength());
  }
  last_min_firing_ = min_firing;
  if (transfer_) ToView(uv, d_dq);
}

void ForwardModel::EnableHeadTransfer(const kinematics::IcubKinematics& kinematics) {
  eye_kinematics_ = kinematics;
  reference_rig_ = EyesAt(kinematics, bundle_.setup, bundle_.setup.head_rad);
  view_rig_ = reference_rig_;
  transfer_ = false;
}

bool ForwardModel::SetHead(const std::array<double, 6>& head) noexcept {
  bool at_reference = true;
  for (std::size_t i = 0; i < head.size(); ++i) {
    at_reference = at_reference && std::abs(head[i] - bundle_.setup.head_rad[i]) <= 1e-9;
  }
  if (!eye_kinematics_.has_value()) return at_reference;
  transfer_ = !at_reference;
  if (transfer_) view_rig_ = EyesAt(*eye_kinematics_, bundle_.setup, head);
  return true;
}

void ForwardModel::ToView(Eigen::Vector4d* uv,
                          Eigen::Matrix<double, 4, kNumModelJoints>* d_dq) const noexcept {
  StereoFeatures seen;
  Eigen::Matrix4d d_seen_d_reference;
  if (!TransferView(reference_rig_, view_rig_, *uv, &seen,
                    d_dq != nullptr ? &d_seen_d_reference : nullptr)) {
    uv->setConstant(std::numeric_limits<double>::quiet_NaN());
    return;
  }
  *uv = seen;
  if (d_dq != nullptr) *d_dq = d_seen_d_reference * *d_dq;
}

void ForwardModel::Predict(const JointVector& q, FeatureVector* features,
                           FeatureJacobian* jacobian) {
  const NetworkSet* set = slot_.Acquire();
  std::array<double, kNumModelInputs> x{};
  for (int j = 0; j < kNumModelJoints; ++j) x[Sz(j)] = q[j];
  std::array<double, kNumModelJoints> g{};
  double min_firing = std::numeric_limits<double>::infinity();
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int k = 0; k < 3; ++k) x[Sz(kNumModelJoints + k)] = markers_[Sz(m)][k];
    for (int f = 0; f < kFeaturesPerMarker; ++f) {
      const anfis::Model& net = set->networks[Sz(f)];
      const int row = FeatureIndex(m, f);
      if (jacobian != nullptr) {
        (*features)[row] = net.EvaluateWithGradient(x, g, &workspace_);
        for (int j = 0; j < kNumModelJoints; ++j) (*jacobian)(row, j) = g[Sz(j)];
      } else {
        (*features)[row] = net.Evaluate(x, &workspace_);
      }
      min_firing = std::min(min_firing, workspace_.max_firing_strength());
    }
    if (transfer_) {
      const int row = FeatureIndex(m, 0);
      Eigen::Vector4d uv = features->segment<kFeaturesPerMarker>(row);
      if (jacobian != nullptr) {
        Eigen::Matrix<double, kFeaturesPerMarker, kNumModelJoints> d_dq =
            jacobian->middleRows<kFeaturesPerMarker>(row);
        ToView(&uv, &d_dq);
        jacobian->middleRows<kFeaturesPerMarker>(row) = d_dq;
      } else {
        ToView(&uv, nullptr);
      }
      features->segment<kFeaturesPerMarker>(row) = uv;
    }
  }
  last_min_firing_ = min_firing;
}

// ---------------------------------------------------------------------------------------------

ForwardModelAdapter::ForwardModelAdapter(ForwardModel* model, const AdaptationOptions& options,
                                         const BabblingDataset* prime)
    : model_(model), options_(options) {
  if (model == nullptr) throw std::invalid_argument("ForwardModelAdapter: no model");
  if (!(options.forgetting_factor > 0.0 && options.forgetting_factor <= 1.0)) {
    throw std::invalid_argument(fmt::format(
        "ForwardModelAdapter: forgetting_factor must be in (0, 1], got {}", options.forgetting_factor));
  }
  if (!(options.initial_covariance > 0.0)) {
    throw std::invalid_argument("ForwardModelAdapter: initial_covariance must be > 0");
  }
  if (options.publish_every < 1) {
    throw std::invalid_argument("ForwardModelAdapter: publish_every must be ≥ 1");
  }
  networks_.networks = model->bundle().networks;
  markers_ = MarkerPositions(model->setup());
  workspace_ = WorkspaceFor(networks_.networks);
  anfis::RlsOptions rls;
  rls.forgetting_factor = options.forgetting_factor;
  rls.initial_covariance = options.initial_covariance;
  rls.max_covariance_trace = options.max_covariance_trace;
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    rls_[Sz(f)] = anfis::RlsAdapter(networks_.networks[Sz(f)], rls);
  }
  if (prime != nullptr) {
    for (int f = 0; f < kFeaturesPerMarker; ++f) {
      anfis::Dataset data(kNumModelInputs, prime->source());
      const int eye = f / 2;
      std::array<double, kNumModelInputs> x{};
      for (const Observation& o : prime->observations()) {
        if (!o.seen[Sz(eye)]) continue;
        for (int j = 0; j < kNumModelJoints; ++j) x[Sz(j)] = o.q[j];
        for (int k = 0; k < 3; ++k) x[Sz(kNumModelJoints + k)] = o.p_hand_m[Sz(k)];
        data.Add(x, o.s[Sz(f)]);
      }
      if (data.num_samples() > 0) {
        rls_[Sz(f)].Prime(networks_.networks[Sz(f)], data, options.prime_ridge);
      }
    }
  }
}

void ForwardModelAdapter::Learn(const Capture& capture) {
  // The networks predict in the reference view: a frame taken from another head posture says
  // nothing about them directly.
  for (std::size_t i = 0; i < capture.head.size(); ++i) {
    if (std::abs(capture.head[i] - model_->setup().head_rad[i]) > kSameHeadRad) {
      ++stats_.other_view;
      return;
    }
  }
  const int n = std::min(capture.num_markers, kNumMarkers);
  std::array<double, kNumModelInputs> x{};
  for (int j = 0; j < kNumModelJoints; ++j) x[Sz(j)] = capture.q[Sz(j)];
  double abs_sum = 0.0;
  int abs_count = 0;
  for (int m = 0; m < n; ++m) {
    const MarkerCapture& mc = capture.markers[Sz(m)];
    for (int k = 0; k < 3; ++k) x[Sz(kNumModelJoints + k)] = markers_[Sz(m)][k];
    for (int e = 0; e < 2; ++e) {
      if (!mc.seen[Sz(e)]) continue;
      const double target[2] = {mc.u_px[Sz(e)], mc.v_px[Sz(e)]};
      // Both coordinates of the observation are checked before either is learnt from: a wrong
      // blob is wrong in u and v.
      double err[2];
      bool outlier = false;
      for (int c = 0; c < 2; ++c) {
        const anfis::Model& net = networks_.networks[Sz(2 * e + c)];
        const double y = net.Evaluate(x, &workspace_);
        err[c] = target[c] - y;
        if (!std::isfinite(err[c]) || std::fabs(err[c]) > options_.outlier_px) outlier = true;
      }
      if (outlier) {
        ++stats_.outliers;
        continue;
      }
      for (int c = 0; c < 2; ++c) {
        abs_sum += std::fabs(err[c]);
        ++abs_count;
        anfis::Model* net = &networks_.networks[Sz(2 * e + c)];
        if (rls_[Sz(2 * e + c)].Update(net, x, target[c], &workspace_)) {
          ++stats_.updates;
        } else {
          ++stats_.rejected;
        }
      }
    }
  }
  ++stats_.frames;
  if (abs_count > 0) stats_.mean_abs_error_px = abs_sum / abs_count;
  ++unpublished_;
}

void ForwardModelAdapter::Update(const Capture& capture) {
  Learn(capture);
  if (unpublished_ >= options_.publish_every) Publish();
}

int ForwardModelAdapter::Process() {
  int processed = 0;
  Capture c;
  while (queue_.TryPop(&c)) {
    Learn(c);
    ++processed;
  }
  // One publication for the whole batch: the reader only ever needs the newest.
  if (unpublished_ >= options_.publish_every) Publish();
  return processed;
}

void ForwardModelAdapter::Publish() {
  ++networks_.version;
  model_->slot().Publish(std::make_unique<NetworkSet>(networks_));
  ++stats_.published;
  unpublished_ = 0;
}

AdaptationStats ForwardModelAdapter::stats() const {
  AdaptationStats s = stats_;
  s.dropped = static_cast<std::int64_t>(queue_.dropped());
  return s;
}

}  // namespace cubreach::control
