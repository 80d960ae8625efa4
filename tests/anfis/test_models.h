#pragma once

// Random models and data shared by the anfis tests.

#include <random>
#include <vector>

#include "control/anfis/model.h"

namespace cubreach::anfis::testing {

/// A random model: `mfs_per_input` MFs per input (grid rules, every combination) when `grid`,
/// else `num_rules` rules each with its own MF per input (the genfis2 shape). MF types are
/// drawn per MF when `mixed`, else all `type`.
inline Model RandomModel(std::mt19937_64& rng, int num_inputs, bool grid, int mfs_per_input,
                         int num_rules, MfType type, bool mixed, Order order = Order::kFirst) {
  std::uniform_real_distribution<double> centre(-1.0, 1.0);
  std::uniform_real_distribution<double> width(0.4, 1.2);
  std::uniform_real_distribution<double> slope(1.0, 3.0);
  std::uniform_real_distribution<double> coef(-2.0, 2.0);
  std::bernoulli_distribution coin(0.5);
  ModelSpec spec;
  spec.order = order;
  const int per_input = grid ? mfs_per_input : num_rules;
  for (int j = 0; j < num_inputs; ++j) {
    InputVariable in;
    in.name = "x" + std::to_string(j + 1);
    in.range_min = -1.0;
    in.range_max = 1.0;
    for (int k = 0; k < per_input; ++k) {
      MembershipFunction mf;
      mf.name = "in" + std::to_string(j + 1) + "mf" + std::to_string(k + 1);
      mf.type = mixed ? (coin(rng) ? MfType::kGbell : MfType::kGauss) : type;
      if (mf.type == MfType::kGbell) {
        mf.params = {width(rng), slope(rng), centre(rng)};
      } else {
        mf.params = {width(rng), centre(rng)};
      }
      in.mfs.push_back(mf);
    }
    spec.inputs.push_back(in);
  }
  spec.output = {"y", -5.0, 5.0};
  int total = 1;
  if (grid) {
    for (int j = 0; j < num_inputs; ++j) total *= mfs_per_input;
  } else {
    total = num_rules;
  }
  for (int r = 0; r < total; ++r) {
    Rule rule;
    int rest = r;
    for (int j = num_inputs - 1; j >= 0; --j) {
      rule.antecedent.insert(rule.antecedent.begin(), grid ? rest % mfs_per_input : r);
      if (grid) rest /= mfs_per_input;
    }
    const int nc = order == Order::kFirst ? num_inputs + 1 : 1;
    for (int p = 0; p < nc; ++p) rule.consequent.push_back(coef(rng));
    spec.rules.push_back(rule);
  }
  return Model(spec);
}

inline std::vector<double> RandomInput(std::mt19937_64& rng, int n, double lo = -1.2,
                                       double hi = 1.2) {
  std::uniform_real_distribution<double> u(lo, hi);
  std::vector<double> x(static_cast<std::size_t>(n));
  for (double& v : x) v = u(rng);
  return x;
}

}  // namespace cubreach::anfis::testing
