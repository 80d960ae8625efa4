#pragma once

/// @file
/// A first- or zero-order Takagi–Sugeno fuzzy inference system with product T-norm and
/// normalised weighted-average output: the network that ANFIS trains (Jang 1993).
///
/// The model keeps its parameters as flat structure-of-arrays buffers so that one evaluation
/// walks a few contiguous arrays with no virtual call per rule and no allocation; all scratch
/// space lives in a caller-owned `Workspace`, sized once before a real-time loop starts.

#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/anfis/membership.h"

namespace cubreach::anfis {

/// Any error of this module that is not a file error: a bad model, bad data, bad options.
class AnfisError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Consequent order: f_i = r_i (zero) or f_i = p_i · x + r_i (first).
enum class Order : std::uint8_t { kZero = 0, kFirst = 1 };

/// A premise membership function as stored in model files.
struct MembershipFunction {
  std::string name;
  MfType type{MfType::kGbell};
  /// gbell: (a, b, c); gauss: (σ, c) and a third value that is ignored.
  std::vector<double> params;
};

/// An input variable: name, range (informative: the training data range; inputs outside it
/// are still evaluated, as in the toolbox) and its membership functions.
struct InputVariable {
  std::string name;
  double range_min{0.0};
  double range_max{1.0};
  std::vector<MembershipFunction> mfs;
};

/// The single output variable.
struct OutputVariable {
  std::string name{"output"};
  double range_min{0.0};
  double range_max{1.0};
};

/// One rule: "if x_1 is A_1 and … and x_n is A_n then y = f".
struct Rule {
  /// Per input, the 0-based index of the membership function within that input, or
  /// `kDontCare` when the rule does not test that input.
  std::vector<int> antecedent;
  /// First order: p_1 … p_n, r (n + 1 values, the toolbox's `linear` params order).
  /// Zero order: r (one value).
  std::vector<double> consequent;
  std::string name;  ///< name of the rule's output MF (`out1mf<k>` in the toolbox)
  static constexpr int kDontCare = -1;
};

/// Everything that defines a model, in a form that is easy to build, edit and serialise.
struct ModelSpec {
  std::string name{"anfis"};
  Order order{Order::kFirst};
  std::vector<InputVariable> inputs;
  OutputVariable output;
  std::vector<Rule> rules;
};

class Model;

/// Scratch space for evaluating a model: per-MF and per-rule buffers. Owned by the caller, one
/// per thread; sized by the constructor or `Reserve`, never resized by an evaluation. A workspace
/// sized for one model serves any model that `Fits` (e.g. a retrained model of the same shape
/// swapped in by pointer). Copyable and movable.
class Workspace {
 public:
  Workspace() = default;
  /// Sized for `model`.
  explicit Workspace(const Model& model);
  /// Sized for any model with at most this many inputs, rules and membership functions.
  Workspace(int max_inputs, int max_rules, int max_mfs);

  /// Grows the buffers (allocating) so that `model` fits. Not for the real-time path.
  void Reserve(const Model& model);
  void Reserve(int max_inputs, int max_rules, int max_mfs);

  /// True when evaluating `model` with this workspace needs no allocation.
  bool Fits(const Model& model) const noexcept;

  /// After a successful evaluation: the normalised firing strengths w̄_i, one per rule.
  std::span<const double> normalized_firing() const {
    return {normalized_.data(), static_cast<std::size_t>(last_num_rules_)};
  }
  /// After a successful evaluation: the rule outputs f_i.
  std::span<const double> rule_outputs() const {
    return {rule_out_.data(), static_cast<std::size_t>(last_num_rules_)};
  }
  /// After an evaluation: the largest unnormalised firing strength max_i w_i. Small values
  /// (e.g. < 1e-6) mean the input lies far from every rule: the model is extrapolating.
  double max_firing_strength() const;

 private:
  friend class Model;
  std::vector<double> mf_log_;      // per MF (+1 "don't care" slot): log-domain part (gauss)
  std::vector<double> mf_mul_;      // per MF (+1): multiplicative part (gbell μ)
  std::vector<double> mf_dx_;       // per MF (+1): ∂ log μ / ∂x
  std::vector<double> normalized_;  // per rule: log w_i, then w_i, then w̄_i
  std::vector<double> rule_out_;    // per rule: f_i
  int max_inputs_{0};
  int max_rules_{0};
  int max_mfs_{0};
  int last_num_rules_{0};
  double last_log_scale_{-std::numeric_limits<double>::infinity()};
  double last_max_scaled_{0.0};
};

/// A validated Takagi–Sugeno model (see the file comment). Copyable and movable; evaluation is
/// const and thread-safe given one Workspace per thread.
class Model {
 public:
  /// The empty model (no inputs, no rules); evaluating it returns NaN.
  Model() = default;
  /// Validates `spec` (matching sizes, finite parameters, non-zero widths, at least one rule)
  /// and builds the flat representation. Throws AnfisError naming the offending element.
  explicit Model(const ModelSpec& spec);

  /// Reconstructs the editable description (names, ranges, parameters).
  ModelSpec ToSpec() const;

  int num_inputs() const { return num_inputs_; }
  int num_rules() const { return num_rules_; }
  /// Total number of membership functions over all inputs.
  int num_mfs() const { return static_cast<int>(mf_type_.size()); }
  Order order() const { return order_; }
  const std::string& name() const { return name_; }
  void set_name(std::string name) { name_ = std::move(name); }

  /// Premise (membership-function) parameters, MF after MF in input order, each MF's own
  /// parameters in its type's order: gbell (a, b, c), gauss (σ, c).
  std::span<const double> premise_params() const { return premise_; }
  int num_premise_params() const { return static_cast<int>(premise_.size()); }
  /// Replaces all premise parameters (same layout as premise_params()). Throws AnfisError on a
  /// wrong size, a non-finite value or a zero width.
  void SetPremiseParams(std::span<const double> params);

  /// Consequents, rule-major with stride num_inputs() + 1: p_1 … p_n, r. In a zero-order model
  /// the p entries are 0 and only r is used.
  std::span<const double> consequents() const { return consequents_; }
  /// Writable consequents (the layout of consequents()); for RLS adaptation and tools. Writing
  /// non-zero p entries of a zero-order model is allowed but they are ignored.
  std::span<double> mutable_consequents() { return consequents_; }
  /// Number of consequent parameters that training fits: R(n + 1) or R.
  int num_consequent_params() const {
    return order_ == Order::kFirst ? num_rules_ * (num_inputs_ + 1) : num_rules_;
  }
  /// Premise plus consequent parameters.
  int num_params() const { return num_premise_params() + num_consequent_params(); }

  /// Membership function m (global index, 0 ≤ m < num_mfs()).
  MfType mf_type(int m) const { return mf_type_[static_cast<std::size_t>(m)]; }
  int mf_input(int m) const { return mf_input_[static_cast<std::size_t>(m)]; }
  /// Offset of MF m's parameters in premise_params().
  int mf_param_offset(int m) const { return mf_param_offset_[static_cast<std::size_t>(m)]; }
  /// Global MF index tested by rule i on input j, or num_mfs() for "don't care".
  int rule_mf(int i, int j) const {
    return rule_mf_[static_cast<std::size_t>(i) * static_cast<std::size_t>(num_inputs_) +
                    static_cast<std::size_t>(j)];
  }
  /// Index of the first MF of input j in the global numbering, and one past its last.
  int input_mf_begin(int j) const { return input_mf_begin_[static_cast<std::size_t>(j)]; }
  int input_mf_end(int j) const { return input_mf_begin_[static_cast<std::size_t>(j) + 1]; }

  double input_range_min(int j) const { return input_ranges_[2 * static_cast<std::size_t>(j)]; }
  double input_range_max(int j) const { return input_ranges_[2 * static_cast<std::size_t>(j) + 1]; }
  /// Replaces the informative input range of input j.
  void SetInputRange(int j, double min, double max);
  double output_range_min() const { return output_range_[0]; }
  double output_range_max() const { return output_range_[1]; }
  void SetOutputRange(double min, double max);

  /// y(x). Real-time safe: no allocation, no lock, no exception. Returns NaN when x has the
  /// wrong size or a non-finite entry, or when `workspace` does not fit this model.
  ///
  /// Firing strengths are normalised in the log domain (w_i·e^{−s} with s the largest log firing
  /// strength), which leaves y unchanged but keeps it defined where every w_i would underflow.
  double Evaluate(std::span<const double> x, Workspace* workspace) const noexcept;

  /// y(x) and ∂y/∂x_j for j < dy_dx.size() (pass a shorter span to get only the first partials,
  /// e.g. the joint-angle inputs). Real-time safe as Evaluate. On failure returns NaN and fills
  /// dy_dx with NaN.
  double EvaluateWithGradient(std::span<const double> x, std::span<double> dy_dx,
                              Workspace* workspace) const noexcept;

  /// Layers 1–3 only: the normalised firing strengths w̄ (size num_rules()). Returns false
  /// (and leaves w̄ unspecified) on the failures listed for Evaluate.
  bool NormalizedFiring(std::span<const double> x, std::span<double> wbar,
                        Workspace* workspace) const noexcept;

  /// The least-squares regressor of one sample: rule-major w̄_i x_1 … w̄_i x_n, w̄_i (first
  /// order) or w̄_i (zero order); size num_consequent_params().
  void BuildRegressor(std::span<const double> x, std::span<const double> wbar,
                      std::span<double> regressor) const noexcept;
  /// Writes consequent parameters given in regressor order (the inverse of the layout above).
  void SetConsequentsFromRegressorOrder(std::span<const double> theta) noexcept;
  /// Reads consequent parameters in regressor order.
  void GetConsequentsInRegressorOrder(std::span<double> theta) const noexcept;

  /// Batch evaluation of row-major inputs (num_samples × num_inputs). Real-time safe.
  void EvaluateBatch(std::span<const double> inputs, std::span<double> outputs,
                     Workspace* workspace) const noexcept;
  /// Batch evaluation with gradients (row-major num_samples × num_inputs).
  void EvaluateBatchWithGradient(std::span<const double> inputs, std::span<double> outputs,
                                 std::span<double> gradients, Workspace* workspace) const noexcept;

 private:
  template <bool kGradient>
  double Run(const double* x, double* dy_dx, int num_partials, Workspace* ws) const noexcept;
  bool Layers123(const double* x, bool want_dx, Workspace* ws) const noexcept;
  // Layer 3: w̄ = w / Σ w in place (ws->normalized_), w scaled by exp(−scale). False when the
  // sum is not positive and finite.
  bool NormaliseFiringStrengths(double scale, Workspace* ws) const noexcept;
  void RefreshDerived();

  std::string name_{"anfis"};
  Order order_{Order::kFirst};
  int num_inputs_{0};
  int num_rules_{0};
  // Per MF (flat, grouped by input).
  std::vector<MfType> mf_type_;
  std::vector<int> mf_input_;
  std::vector<int> mf_param_offset_;
  std::vector<double> premise_;
  std::vector<int> input_mf_begin_;  // num_inputs + 1
  // Derived per MF, refreshed whenever premise_ changes: centre, and 1/(2σ²) or 1/a, and b.
  std::vector<double> mf_c_;
  std::vector<double> mf_k_;
  std::vector<double> mf_b_;
  bool all_gauss_{true};
  bool all_gbell_{true};
  // Clustered (genfis2) structure: all Gaussian, every MF used by exactly one rule, no "don't
  // care". Layer 1–2 then run rule-major over contiguous centres and 1/(2σ²), without gathers.
  bool per_rule_gauss_{false};
  std::vector<double> rule_c_;  // num_rules × num_inputs
  std::vector<double> rule_k_;  // num_rules × num_inputs
  // Per rule.
  std::vector<int> rule_mf_;         // num_rules × num_inputs; num_mfs() = don't care
  std::vector<double> consequents_;  // num_rules × (num_inputs + 1)
  // Names and ranges (not used by evaluation).
  std::vector<std::string> input_names_;
  std::vector<double> input_ranges_;  // 2 per input
  std::vector<std::string> mf_names_;
  std::vector<std::string> rule_names_;
  std::string output_name_{"output"};
  double output_range_[2]{0.0, 1.0};
};

}  // namespace cubreach::anfis
