#include "control/anfis/model.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "control/anfis/vector_kernels.h"
#include "core/config_schema.h"

namespace cubreach::anfis {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::size_t Sz(int v) {
  return static_cast<std::size_t>(v);
}

void CheckFinite(double v, const std::string& what) {
  if (!std::isfinite(v)) throw AnfisError(fmt::format("{} is not finite ({})", what, v));
}
}  // namespace

std::string_view MfTypeName(MfType type) {
  return type == MfType::kGbell ? "gbell" : "gauss";
}

// ---------------------------------------------------------------------------------------------
// Workspace

Workspace::Workspace(const Model& model) {
  Reserve(model);
}

Workspace::Workspace(int max_inputs, int max_rules, int max_mfs) {
  Reserve(max_inputs, max_rules, max_mfs);
}

void Workspace::Reserve(const Model& model) {
  Reserve(model.num_inputs(), model.num_rules(), model.num_mfs());
}

void Workspace::Reserve(int max_inputs, int max_rules, int max_mfs) {
  max_inputs_ = std::max(max_inputs_, max_inputs);
  max_rules_ = std::max(max_rules_, max_rules);
  max_mfs_ = std::max(max_mfs_, max_mfs);
  mf_log_.resize(Sz(max_mfs_) + 1);
  mf_mul_.resize(Sz(max_mfs_) + 1);
  mf_dx_.resize(Sz(max_mfs_) + 1);
  normalized_.resize(Sz(max_rules_));
  rule_out_.resize(Sz(max_rules_));
}

bool Workspace::Fits(const Model& model) const noexcept {
  return model.num_inputs() <= max_inputs_ && model.num_rules() <= max_rules_ &&
         model.num_mfs() <= max_mfs_;
}

double Workspace::max_firing_strength() const {
  return std::exp(last_log_scale_) * last_max_scaled_;
}

// ---------------------------------------------------------------------------------------------
// Construction

Model::Model(const ModelSpec& spec) {
  name_ = spec.name;
  order_ = spec.order;
  num_inputs_ = static_cast<int>(spec.inputs.size());
  num_rules_ = static_cast<int>(spec.rules.size());
  if (num_inputs_ == 0) throw AnfisError("the model has no inputs");
  if (num_rules_ == 0) throw AnfisError("the model has no rules");
  if (spec.order != Order::kZero && spec.order != Order::kFirst) {
    throw AnfisError("the consequent order must be 0 or 1");
  }
  input_mf_begin_.push_back(0);
  for (int j = 0; j < num_inputs_; ++j) {
    const InputVariable& in = spec.inputs[Sz(j)];
    const std::string where = fmt::format("input {} ('{}')", j + 1, config::Excerpt(in.name));
    if (in.mfs.empty()) throw AnfisError(where + " has no membership functions");
    CheckFinite(in.range_min, where + " range minimum");
    CheckFinite(in.range_max, where + " range maximum");
    if (in.range_min > in.range_max) {
      throw AnfisError(
          fmt::format("{} has range [{}, {}] with min > max", where, in.range_min, in.range_max));
    }
    input_names_.push_back(in.name);
    input_ranges_.push_back(in.range_min);
    input_ranges_.push_back(in.range_max);
    for (std::size_t k = 0; k < in.mfs.size(); ++k) {
      const MembershipFunction& mf = in.mfs[k];
      const std::string mf_where =
          fmt::format("{} MF {} ('{}')", where, k + 1, config::Excerpt(mf.name));
      if (mf.type != MfType::kGbell && mf.type != MfType::kGauss) {
        throw AnfisError(mf_where + " has an unsupported type");
      }
      const int np = NumMfParams(mf.type);
      if (static_cast<int>(mf.params.size()) < np) {
        throw AnfisError(fmt::format("{} ({}) needs {} parameters, has {}", mf_where,
                                     MfTypeName(mf.type), np, mf.params.size()));
      }
      mf_type_.push_back(mf.type);
      mf_input_.push_back(j);
      mf_param_offset_.push_back(static_cast<int>(premise_.size()));
      for (int p = 0; p < np; ++p) premise_.push_back(mf.params[Sz(p)]);
      mf_names_.push_back(mf.name);
    }
    input_mf_begin_.push_back(static_cast<int>(mf_type_.size()));
  }
  const int stride = num_inputs_ + 1;
  const int sentinel = num_mfs();
  rule_mf_.reserve(Sz(num_rules_) * Sz(num_inputs_));
  consequents_.assign(Sz(num_rules_) * Sz(stride), 0.0);
  for (int i = 0; i < num_rules_; ++i) {
    const Rule& rule = spec.rules[Sz(i)];
    const std::string where = fmt::format("rule {}", i + 1);
    if (static_cast<int>(rule.antecedent.size()) != num_inputs_) {
      throw AnfisError(fmt::format("{} tests {} inputs, the model has {}", where,
                                   rule.antecedent.size(), num_inputs_));
    }
    bool any = false;
    for (int j = 0; j < num_inputs_; ++j) {
      const int k = rule.antecedent[Sz(j)];
      const int count = input_mf_begin_[Sz(j) + 1] - input_mf_begin_[Sz(j)];
      if (k == Rule::kDontCare) {
        rule_mf_.push_back(sentinel);
        continue;
      }
      if (k < 0 || k >= count) {
        throw AnfisError(
            fmt::format("{} uses MF {} of input {}, which has {} MFs", where, k + 1, j + 1, count));
      }
      rule_mf_.push_back(input_mf_begin_[Sz(j)] + k);
      any = true;
    }
    if (!any) throw AnfisError(where + " tests no input");
    const std::size_t expected = order_ == Order::kFirst ? Sz(stride) : 1;
    if (rule.consequent.size() != expected) {
      throw AnfisError(fmt::format("{} has {} consequent parameters, a {}-order model needs {}",
                                   where, rule.consequent.size(),
                                   order_ == Order::kFirst ? "first" : "zero", expected));
    }
    for (std::size_t p = 0; p < expected; ++p) {
      CheckFinite(rule.consequent[p], fmt::format("{} consequent parameter {}", where, p + 1));
    }
    double* dst = consequents_.data() + Sz(i) * Sz(stride);
    if (order_ == Order::kFirst) {
      std::copy(rule.consequent.begin(), rule.consequent.end(), dst);
    } else {
      dst[num_inputs_] = rule.consequent[0];
    }
    rule_names_.push_back(rule.name.empty() ? fmt::format("out1mf{}", i + 1) : rule.name);
  }
  output_name_ = spec.output.name;
  SetOutputRange(spec.output.range_min, spec.output.range_max);
  SetPremiseParams(std::vector<double>(premise_));
}

ModelSpec Model::ToSpec() const {
  ModelSpec spec;
  spec.name = name_;
  spec.order = order_;
  for (int j = 0; j < num_inputs_; ++j) {
    InputVariable in;
    in.name = input_names_[Sz(j)];
    in.range_min = input_range_min(j);
    in.range_max = input_range_max(j);
    for (int m = input_mf_begin(j); m < input_mf_end(j); ++m) {
      MembershipFunction mf;
      mf.name = mf_names_[Sz(m)];
      mf.type = mf_type(m);
      const auto begin = premise_.begin() + mf_param_offset(m);
      mf.params.assign(begin, begin + NumMfParams(mf.type));
      in.mfs.push_back(std::move(mf));
    }
    spec.inputs.push_back(std::move(in));
  }
  spec.output.name = output_name_;
  spec.output.range_min = output_range_[0];
  spec.output.range_max = output_range_[1];
  const int stride = num_inputs_ + 1;
  for (int i = 0; i < num_rules_; ++i) {
    Rule rule;
    for (int j = 0; j < num_inputs_; ++j) {
      const int m = rule_mf(i, j);
      rule.antecedent.push_back(m == num_mfs() ? Rule::kDontCare : m - input_mf_begin(j));
    }
    const double* c = consequents_.data() + Sz(i) * Sz(stride);
    if (order_ == Order::kFirst) {
      rule.consequent.assign(c, c + stride);
    } else {
      rule.consequent.assign(1, c[num_inputs_]);
    }
    rule.name = rule_names_[Sz(i)];
    spec.rules.push_back(std::move(rule));
  }
  return spec;
}

void Model::SetPremiseParams(std::span<const double> params) {
  if (params.size() != premise_.size()) {
    throw AnfisError(fmt::format("{} premise parameters given, the model has {}", params.size(),
                                 premise_.size()));
  }
  for (int m = 0; m < num_mfs(); ++m) {
    const int off = mf_param_offset(m);
    const int j = mf_input(m);
    const std::string where = fmt::format("input {} MF {} ('{}')", j + 1, m - input_mf_begin(j) + 1,
                                          config::Excerpt(mf_names_[Sz(m)]));
    for (int p = 0; p < NumMfParams(mf_type(m)); ++p) {
      CheckFinite(params[Sz(off + p)], fmt::format("{} parameter {}", where, p + 1));
    }
    if (params[Sz(off)] == 0.0) {
      throw AnfisError(fmt::format("{} has zero width ({} = 0)", where,
                                   mf_type(m) == MfType::kGbell ? "a" : "sigma"));
    }
  }
  std::copy(params.begin(), params.end(), premise_.begin());
  RefreshDerived();
}

void Model::RefreshDerived() {
  const std::size_t count = mf_type_.size();
  // Detect the clustered structure (see per_rule_gauss_).
  {
    std::vector<int> uses(count + 1, 0);
    for (int m : rule_mf_) ++uses[Sz(m)];
    per_rule_gauss_ = uses[count] == 0;
    for (std::size_t m = 0; m < count && per_rule_gauss_; ++m) {
      per_rule_gauss_ = mf_type_[m] == MfType::kGauss && uses[m] == 1;
    }
  }
  mf_c_.resize(count);
  mf_k_.resize(count);
  mf_b_.resize(count);
  all_gauss_ = true;
  all_gbell_ = true;
  for (std::size_t m = 0; m < count; ++m) {
    const double* p = premise_.data() + mf_param_offset_[m];
    if (mf_type_[m] == MfType::kGauss) {
      mf_c_[m] = p[1];
      mf_k_[m] = 1.0 / (2.0 * p[0] * p[0]);
      mf_b_[m] = 0.0;
      all_gbell_ = false;
    } else {
      mf_c_[m] = p[2];
      mf_k_[m] = 1.0 / p[0];
      mf_b_[m] = p[1];
      all_gauss_ = false;
    }
  }
  rule_c_.clear();
  rule_k_.clear();
  if (per_rule_gauss_) {
    for (int i = 0; i < num_rules_; ++i) {
      for (int j = 0; j < num_inputs_; ++j) {
        const std::size_t m = Sz(rule_mf(i, j));
        rule_c_.push_back(mf_c_[m]);
        rule_k_.push_back(mf_k_[m]);
      }
    }
  }
}

void Model::SetInputRange(int j, double min, double max) {
  CheckFinite(min, "input range minimum");
  CheckFinite(max, "input range maximum");
  if (min > max) throw AnfisError(fmt::format("input range [{}, {}] has min > max", min, max));
  input_ranges_[2 * Sz(j)] = min;
  input_ranges_[2 * Sz(j) + 1] = max;
}

void Model::SetOutputRange(double min, double max) {
  CheckFinite(min, "output range minimum");
  CheckFinite(max, "output range maximum");
  if (min > max) throw AnfisError(fmt::format("output range [{}, {}] has min > max", min, max));
  output_range_[0] = min;
  output_range_[1] = max;
}

// ---------------------------------------------------------------------------------------------
// Evaluation

// Layers 1–3. On success ws->normalized_ holds w̄ and ws->mf_dx_ holds ∂ log μ/∂x (if asked).
bool Model::Layers123(const double* x, bool want_dx, Workspace* ws) const noexcept {
  if (num_rules_ == 0 || ws == nullptr || !ws->Fits(*this)) return false;
  const int n = num_inputs_;
  for (int j = 0; j < n; ++j) {
    if (!std::isfinite(x[j])) return false;
  }
  const int num_mf = num_mfs();
  double* w = ws->normalized_.data();
  if (per_rule_gauss_) {
    // Clustered fast path: log w_i = −Σ_j (x_j − c_ij)² k_ij over contiguous rows.
    const double* rc = rule_c_.data();
    const double* rk = rule_k_.data();
    double* gx = ws->mf_dx_.data();
    double scale = -kInf;
    for (int i = 0; i < num_rules_; ++i) {
      const std::size_t row = Sz(i) * Sz(n);
      double s = 0.0;
      for (int j = 0; j < n; ++j) {
        const double d = x[j] - rc[row + Sz(j)];
        s -= d * d * rk[row + Sz(j)];
      }
      if (want_dx) {  // rule-major here (each MF belongs to one rule): no scatter, no gather
        for (int j = 0; j < n; ++j)
          gx[row + Sz(j)] = -2.0 * (x[j] - rc[row + Sz(j)]) * rk[row + Sz(j)];
      }
      w[i] = s;
      scale = std::max(scale, s);
    }
    for (int i = 0; i < num_rules_; ++i) w[i] -= scale;
    detail::ExpNonPositiveBatch(w, num_rules_);
    return NormaliseFiringStrengths(scale, ws);
  }
  double* le = ws->mf_log_.data();
  double* mul = ws->mf_mul_.data();
  double* gx = ws->mf_dx_.data();
  const double* c = mf_c_.data();
  const double* k = mf_k_.data();
  const int* in = mf_input_.data();
  // Layer 1: one pass over all MFs. Gaussians contribute in the log domain so that a rule of
  // Gaussians costs one exp instead of one per input; bells contribute μ multiplicatively.
  if (all_gauss_) {
    for (int m = 0; m < num_mf; ++m) {
      const double d = x[in[m]] - c[m];
      le[m] = -d * d * k[m];
      if (want_dx) gx[m] = -2.0 * d * k[m];
    }
  } else {
    const double* b = mf_b_.data();
    const MfType* type = mf_type_.data();
    // Bells: t = ((x − c)/a)² into mul, then t^b into le for all MFs in one vectorised pass
    // (a Gaussian's t = 1 gives 1, unused).
    for (int m = 0; m < num_mf; ++m) {
      const double d = x[in[m]] - c[m];
      mul[m] = type[m] == MfType::kGauss ? 1.0 : d * k[m] * d * k[m];
    }
    detail::PowBatch(mul, b, le, num_mf);
    for (int m = 0; m < num_mf; ++m) {
      const double d = x[in[m]] - c[m];
      if (type[m] == MfType::kGauss) {
        le[m] = -d * d * k[m];
        mul[m] = 1.0;
        if (want_dx) gx[m] = -2.0 * d * k[m];
      } else {
        const double mu = 1.0 / (1.0 + le[m]);
        le[m] = 0.0;
        mul[m] = mu;
        // ∂ log μ/∂x = −2b(1 − μ)/(x − c); 0 at x = c (the toolbox's special case).
        if (want_dx) gx[m] = d == 0.0 ? 0.0 : -2.0 * b[m] * (1.0 - mu) / d;
      }
    }
  }
  le[num_mf] = 0.0;
  mul[num_mf] = 1.0;
  gx[num_mf] = 0.0;
  // Layer 2: firing strengths w_i = exp(Σ log-part) · Π mul-part, scaled by exp(−max log-part).
  const int* idx = rule_mf_.data();
  double scale = 0.0;
  if (!all_gbell_) {
    scale = -kInf;
    for (int i = 0; i < num_rules_; ++i) {
      const int* r = idx + Sz(i) * Sz(n);
      double s = 0.0;
      for (int j = 0; j < n; ++j) s += le[r[j]];
      w[i] = s;
      scale = std::max(scale, s);
    }
    for (int i = 0; i < num_rules_; ++i) w[i] -= scale;
    detail::ExpNonPositiveBatch(w, num_rules_);
  } else {
    for (int i = 0; i < num_rules_; ++i) w[i] = 1.0;
  }
  if (!all_gauss_) {
    for (int i = 0; i < num_rules_; ++i) {
      const int* r = idx + Sz(i) * Sz(n);
      double p = w[i];
      for (int j = 0; j < n; ++j) p *= mul[r[j]];
      w[i] = p;
    }
  }
  return NormaliseFiringStrengths(scale, ws);
}

bool Model::NormaliseFiringStrengths(double scale, Workspace* ws) const noexcept {
  double* w = ws->normalized_.data();
  double total = 0.0;
  double peak = 0.0;
  for (int i = 0; i < num_rules_; ++i) {
    total += w[i];
    peak = std::max(peak, w[i]);
  }
  ws->last_num_rules_ = num_rules_;
  ws->last_log_scale_ = scale;
  ws->last_max_scaled_ = peak;
  if (!(total > 0.0) || !std::isfinite(total)) return false;
  const double inv = 1.0 / total;
  for (int i = 0; i < num_rules_; ++i) w[i] *= inv;
  return true;
}

template <bool kGradient>
double Model::Run(const double* x, double* dy_dx, int num_partials, Workspace* ws) const noexcept {
  if (!Layers123(x, kGradient, ws)) {
    if (ws != nullptr) ws->last_num_rules_ = 0;
    for (int j = 0; j < num_partials; ++j) dy_dx[j] = kNaN;
    return kNaN;
  }
  const int n = num_inputs_;
  const std::size_t stride = Sz(n) + 1;
  const double* wbar = ws->normalized_.data();
  double* f = ws->rule_out_.data();
  const double* cons = consequents_.data();
  // Layers 4–5.
  double y = 0.0;
  if (order_ == Order::kFirst) {
    for (int i = 0; i < num_rules_; ++i) {
      const double* p = cons + Sz(i) * stride;
      double fi = p[n];
      for (int j = 0; j < n; ++j) fi += p[j] * x[j];
      f[i] = fi;
      y += wbar[i] * fi;
    }
  } else {
    for (int i = 0; i < num_rules_; ++i) {
      f[i] = cons[Sz(i) * stride + Sz(n)];
      y += wbar[i] * f[i];
    }
  }
  if constexpr (kGradient) {
    // ∂y/∂x_j = Σ_i w̄_i [ (∂ log w_i/∂x_j)(f_i − y) + p_ij ].
    for (int j = 0; j < num_partials; ++j) dy_dx[j] = 0.0;
    const double* gx = ws->mf_dx_.data();
    const int* idx = rule_mf_.data();
    const bool first = order_ == Order::kFirst;
    for (int i = 0; i < num_rules_; ++i) {
      const int* r = idx + Sz(i) * Sz(n);
      const double* p = cons + Sz(i) * stride;
      const double t = wbar[i] * (f[i] - y);
      if (per_rule_gauss_) {  // ∂ log μ/∂x stored rule-major by Layers123
        const double* g = gx + Sz(i) * Sz(n);
        if (first) {
          for (int j = 0; j < num_partials; ++j) dy_dx[j] += t * g[j] + wbar[i] * p[j];
        } else {
          for (int j = 0; j < num_partials; ++j) dy_dx[j] += t * g[j];
        }
      } else if (first) {
        for (int j = 0; j < num_partials; ++j) dy_dx[j] += t * gx[r[j]] + wbar[i] * p[j];
      } else {
        for (int j = 0; j < num_partials; ++j) dy_dx[j] += t * gx[r[j]];
      }
    }
  }
  return y;
}

double Model::Evaluate(std::span<const double> x, Workspace* workspace) const noexcept {
  if (static_cast<int>(x.size()) != num_inputs_) return kNaN;
  return Run<false>(x.data(), nullptr, 0, workspace);
}

double Model::EvaluateWithGradient(std::span<const double> x, std::span<double> dy_dx,
                                   Workspace* workspace) const noexcept {
  const int partials = std::min(static_cast<int>(dy_dx.size()), num_inputs_);
  if (static_cast<int>(x.size()) != num_inputs_) {
    for (double& d : dy_dx) d = kNaN;
    return kNaN;
  }
  for (std::size_t j = Sz(partials); j < dy_dx.size(); ++j) dy_dx[j] = kNaN;
  return Run<true>(x.data(), dy_dx.data(), partials, workspace);
}

bool Model::NormalizedFiring(std::span<const double> x, std::span<double> wbar,
                             Workspace* workspace) const noexcept {
  if (static_cast<int>(x.size()) != num_inputs_ || static_cast<int>(wbar.size()) < num_rules_) {
    return false;
  }
  if (!Layers123(x.data(), false, workspace)) return false;
  std::copy_n(workspace->normalized_.data(), num_rules_, wbar.data());
  return true;
}

void Model::BuildRegressor(std::span<const double> x, std::span<const double> wbar,
                           std::span<double> regressor) const noexcept {
  const int n = num_inputs_;
  if (order_ == Order::kFirst) {
    double* out = regressor.data();
    for (int i = 0; i < num_rules_; ++i) {
      const double wi = wbar[Sz(i)];
      for (int j = 0; j < n; ++j) *out++ = wi * x[Sz(j)];
      *out++ = wi;
    }
  } else {
    std::copy_n(wbar.data(), num_rules_, regressor.data());
  }
}

void Model::SetConsequentsFromRegressorOrder(std::span<const double> theta) noexcept {
  const std::size_t stride = Sz(num_inputs_) + 1;
  if (order_ == Order::kFirst) {
    std::copy_n(theta.data(), consequents_.size(), consequents_.data());
  } else {
    for (int i = 0; i < num_rules_; ++i) consequents_[Sz(i) * stride + stride - 1] = theta[Sz(i)];
  }
}

void Model::GetConsequentsInRegressorOrder(std::span<double> theta) const noexcept {
  const std::size_t stride = Sz(num_inputs_) + 1;
  if (order_ == Order::kFirst) {
    std::copy_n(consequents_.data(), consequents_.size(), theta.data());
  } else {
    for (int i = 0; i < num_rules_; ++i) theta[Sz(i)] = consequents_[Sz(i) * stride + stride - 1];
  }
}

void Model::EvaluateBatch(std::span<const double> inputs, std::span<double> outputs,
                          Workspace* workspace) const noexcept {
  const std::size_t n = Sz(num_inputs_);
  for (std::size_t s = 0; s < outputs.size(); ++s) {
    outputs[s] = (s + 1) * n <= inputs.size() && n > 0
                     ? Run<false>(inputs.data() + s * n, nullptr, 0, workspace)
                     : kNaN;
  }
}

void Model::EvaluateBatchWithGradient(std::span<const double> inputs, std::span<double> outputs,
                                      std::span<double> gradients,
                                      Workspace* workspace) const noexcept {
  const std::size_t n = Sz(num_inputs_);
  for (std::size_t s = 0; s < outputs.size(); ++s) {
    if ((s + 1) * n > inputs.size() || (s + 1) * n > gradients.size() || n == 0) {
      outputs[s] = kNaN;
      continue;
    }
    outputs[s] = Run<true>(inputs.data() + s * n, gradients.data() + s * n, num_inputs_, workspace);
  }
}

}  // namespace cubreach::anfis
