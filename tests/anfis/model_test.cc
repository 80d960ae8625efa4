// The model: membership functions and their derivatives, evaluation against a direct
// implementation of Jang's five layers, and the analytic input gradient against central finite
// differences on random models.

#include "control/anfis/model.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "control/anfis/membership.h"
#include "tests/anfis/test_models.h"

namespace cubreach::anfis {
namespace {

using testing::RandomInput;
using testing::RandomModel;

// Layers 1–5 written out as in the paper (products of μ, no log-domain tricks).
double DirectEvaluate(const Model& model, const std::vector<double>& x) {
  const ModelSpec spec = model.ToSpec();
  double num = 0.0;
  double den = 0.0;
  for (const Rule& rule : spec.rules) {
    double w = 1.0;
    for (std::size_t j = 0; j < x.size(); ++j) {
      if (rule.antecedent[j] == Rule::kDontCare) continue;
      const MembershipFunction& mf =
          spec.inputs[j].mfs[static_cast<std::size_t>(rule.antecedent[j])];
      w *= mf.type == MfType::kGbell ? Gbell(x[j], mf.params[0], mf.params[1], mf.params[2])
                                     : Gauss(x[j], mf.params[0], mf.params[1]);
    }
    double f = rule.consequent.back();
    if (spec.order == Order::kFirst) {
      for (std::size_t j = 0; j < x.size(); ++j) f += rule.consequent[j] * x[j];
    }
    num += w * f;
    den += w;
  }
  return num / den;
}

TEST(AnfisMembership, GbellValuesAndCrossing) {
  EXPECT_DOUBLE_EQ(Gbell(0.0, 2.0, 2.0, 0.0), 1.0);
  // At x = c ± a the bell is 0.5 for any b.
  EXPECT_DOUBLE_EQ(Gbell(3.0, 2.0, 1.7, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(Gbell(-1.0, 2.0, 0.3, 1.0), 0.5);
  // Non-integer b with x < c is well defined (pow of the squared ratio).
  EXPECT_TRUE(std::isfinite(Gbell(-3.0, 1.0, 1.5, 0.0)));
  EXPECT_NEAR(Gbell(-3.0, 1.0, 1.5, 0.0), 1.0 / (1.0 + std::pow(9.0, 1.5)), 1e-15);
  EXPECT_NEAR(Gauss(1.0, 2.0, 3.0), std::exp(-0.5), 1e-15);
}

TEST(AnfisMembership, DerivativesMatchFiniteDifferences) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double a = 0.3 + std::fabs(u(rng));
    const double b = 0.8 + std::fabs(u(rng));
    const double c = u(rng);
    const double x = u(rng);
    const LogMfDerivatives d = GbellLogDerivatives(x, a, b, c);
    const double mu = Gbell(x, a, b, c);
    const double h = 1e-6;
    EXPECT_NEAR(d.mu, mu, 1e-15);
    EXPECT_NEAR(mu * d.d_params[0], (Gbell(x, a + h, b, c) - Gbell(x, a - h, b, c)) / (2 * h),
                1e-7);
    EXPECT_NEAR(mu * d.d_params[1], (Gbell(x, a, b + h, c) - Gbell(x, a, b - h, c)) / (2 * h),
                1e-7);
    EXPECT_NEAR(mu * d.d_params[2], (Gbell(x, a, b, c + h) - Gbell(x, a, b, c - h)) / (2 * h),
                1e-7);
    EXPECT_NEAR(mu * d.d_x, (Gbell(x + h, a, b, c) - Gbell(x - h, a, b, c)) / (2 * h), 1e-7);
    const double s = a;
    const LogMfDerivatives g = GaussLogDerivatives(x, s, c);
    const double gm = Gauss(x, s, c);
    EXPECT_NEAR(gm * g.d_params[0], (Gauss(x, s + h, c) - Gauss(x, s - h, c)) / (2 * h), 1e-7);
    EXPECT_NEAR(gm * g.d_params[1], (Gauss(x, s, c + h) - Gauss(x, s, c - h)) / (2 * h), 1e-7);
    EXPECT_NEAR(gm * g.d_x, (Gauss(x + h, s, c) - Gauss(x - h, s, c)) / (2 * h), 1e-7);
  }
}

TEST(AnfisMembership, GbellSpecialCases) {
  // x = c: ∂/∂b, ∂/∂c and ∂/∂x are 0 (not NaN); ∂/∂a is 0 because 1 − μ = 0.
  const LogMfDerivatives at_c = GbellLogDerivatives(1.5, 0.7, 2.0, 1.5);
  EXPECT_EQ(at_c.mu, 1.0);
  EXPECT_EQ(at_c.d_params[0], 0.0);
  EXPECT_EQ(at_c.d_params[1], 0.0);
  EXPECT_EQ(at_c.d_params[2], 0.0);
  EXPECT_EQ(at_c.d_x, 0.0);
  // x = c + a: ln|r| = 0, so ∂/∂b is exactly 0 while ∂/∂c is not.
  const LogMfDerivatives at_a = GbellLogDerivatives(2.0, 0.5, 2.0, 1.5);
  EXPECT_EQ(at_a.d_params[1], 0.0);
  EXPECT_NE(at_a.d_params[2], 0.0);
  EXPECT_DOUBLE_EQ(at_a.mu, 0.5);
  // b < 1/2 makes a cusp at x = c; the special case still returns 0.
  const LogMfDerivatives cusp = GbellLogDerivatives(0.0, 1.0, 0.25, 0.0);
  EXPECT_EQ(cusp.d_x, 0.0);
}

TEST(AnfisModel, EvaluateMatchesDirectLayers) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 30; ++trial) {
    const bool grid = trial % 2 == 0;
    const Order order = trial % 5 == 4 ? Order::kZero : Order::kFirst;
    const Model model =
        RandomModel(rng, 1 + trial % 4, grid, 2 + trial % 2, 3 + trial % 5,
                    trial % 3 == 0 ? MfType::kGauss : MfType::kGbell, trial % 3 == 2, order);
    Workspace ws(model);
    for (int k = 0; k < 20; ++k) {
      const std::vector<double> x = RandomInput(rng, model.num_inputs());
      const double ours = model.Evaluate(x, &ws);
      const double direct = DirectEvaluate(model, x);
      EXPECT_NEAR(ours, direct, 1e-12 * std::max(1.0, std::fabs(direct)));
      double sum = 0.0;
      for (double w : ws.normalized_firing()) sum += w;
      EXPECT_NEAR(sum, 1.0, 1e-14);
    }
  }
}

TEST(AnfisModel, GradientMatchesCentralDifferences) {
  std::mt19937_64 rng(12345);
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 1 + trial % 9;
    const bool grid = n <= 4 && trial % 2 == 0;
    const Model model =
        RandomModel(rng, n, grid, 2, 4 + trial % 20, trial % 2 ? MfType::kGauss : MfType::kGbell,
                    trial % 4 == 3, trial % 7 == 6 ? Order::kZero : Order::kFirst);
    Workspace ws(model);
    for (int k = 0; k < 10; ++k) {
      const std::vector<double> x = RandomInput(rng, n);
      std::vector<double> grad(static_cast<std::size_t>(n));
      const double y = model.EvaluateWithGradient(x, grad, &ws);
      EXPECT_NEAR(y, model.Evaluate(x, &ws), 1e-13 * std::max(1.0, std::fabs(y)));
      for (int j = 0; j < n; ++j) {
        const double h = 1e-6;
        std::vector<double> xp = x;
        std::vector<double> xm = x;
        xp[static_cast<std::size_t>(j)] += h;
        xm[static_cast<std::size_t>(j)] -= h;
        const double fd = (model.Evaluate(xp, &ws) - model.Evaluate(xm, &ws)) / (2 * h);
        EXPECT_NEAR(grad[static_cast<std::size_t>(j)], fd, 2e-6 * std::max(1.0, std::fabs(fd)))
            << "trial " << trial << " input " << j;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 1500);
}

TEST(AnfisModel, PartialGradientComputesOnlyTheFirstInputs) {
  std::mt19937_64 rng(3);
  const Model model = RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false);
  Workspace ws(model);
  const std::vector<double> x = RandomInput(rng, 9);
  std::vector<double> full(9);
  std::vector<double> first6(6);
  const double y_full = model.EvaluateWithGradient(x, full, &ws);
  const double y6 = model.EvaluateWithGradient(x, first6, &ws);
  EXPECT_EQ(y_full, y6);
  for (int j = 0; j < 6; ++j)
    EXPECT_EQ(full[static_cast<std::size_t>(j)], first6[static_cast<std::size_t>(j)]);
}

TEST(AnfisModel, FarInputsStayDefinedWhereEveryFiringStrengthUnderflows) {
  std::mt19937_64 rng(5);
  const Model model = RandomModel(rng, 9, false, 0, 30, MfType::kGauss, false);
  Workspace ws(model);
  std::vector<double> x(9, 40.0);  // w_i = exp(−hundreds): all underflow to 0 as products
  std::vector<double> grad(9);
  const double y = model.EvaluateWithGradient(x, grad, &ws);
  EXPECT_TRUE(std::isfinite(y));
  for (double g : grad) EXPECT_TRUE(std::isfinite(g));
  EXPECT_LT(ws.max_firing_strength(), 1e-300);
  // The direct product form has 0/0 there.
  EXPECT_TRUE(std::isnan(DirectEvaluate(model, x)));
}

TEST(AnfisModel, BadCallsReturnNaNWithoutThrowing) {
  std::mt19937_64 rng(9);
  const Model model = RandomModel(rng, 3, true, 2, 0, MfType::kGbell, false);
  Workspace ws(model);
  std::vector<double> grad(3, 0.0);
  EXPECT_TRUE(std::isnan(model.Evaluate(std::vector<double>{1.0, 2.0}, &ws)));
  EXPECT_TRUE(std::isnan(model.Evaluate(std::vector<double>{1.0, NAN, 0.0}, &ws)));
  EXPECT_TRUE(
      std::isnan(model.EvaluateWithGradient(std::vector<double>{1.0, INFINITY, 0.0}, grad, &ws)));
  for (double g : grad) EXPECT_TRUE(std::isnan(g));
  Workspace small(1, 1, 1);
  EXPECT_FALSE(small.Fits(model));
  EXPECT_TRUE(std::isnan(model.Evaluate(std::vector<double>{0.1, 0.2, 0.3}, &small)));
  EXPECT_TRUE(std::isnan(model.Evaluate(std::vector<double>{0.1, 0.2, 0.3}, nullptr)));
  EXPECT_TRUE(std::isnan(Model().Evaluate(std::vector<double>{}, &ws)));
  EXPECT_FALSE(std::isnan(model.Evaluate(std::vector<double>{0.1, 0.2, 0.3}, &ws)));
}

TEST(AnfisModel, BatchMatchesSingle) {
  std::mt19937_64 rng(21);
  const Model model = RandomModel(rng, 4, true, 2, 0, MfType::kGbell, false);
  Workspace ws(model);
  std::vector<double> xs;
  for (int s = 0; s < 50; ++s) {
    const auto x = RandomInput(rng, 4);
    xs.insert(xs.end(), x.begin(), x.end());
  }
  std::vector<double> ys(50);
  std::vector<double> grads(200);
  model.EvaluateBatchWithGradient(xs, ys, grads, &ws);
  std::vector<double> ys2(50);
  model.EvaluateBatch(xs, ys2, &ws);
  for (int s = 0; s < 50; ++s) {
    const std::span<const double> x(xs.data() + 4 * s, 4);
    std::vector<double> g(4);
    EXPECT_EQ(ys[static_cast<std::size_t>(s)], model.EvaluateWithGradient(x, g, &ws));
    EXPECT_EQ(ys2[static_cast<std::size_t>(s)], ys[static_cast<std::size_t>(s)]);
    for (int j = 0; j < 4; ++j)
      EXPECT_EQ(g[static_cast<std::size_t>(j)], grads[static_cast<std::size_t>(4 * s + j)]);
  }
}

TEST(AnfisModel, DontCareAntecedentIsIgnored) {
  ModelSpec spec;
  spec.inputs = {
      {"a", 0, 1, {{"a1", MfType::kGauss, {0.3, 0.0}}, {"a2", MfType::kGauss, {0.3, 1.0}}}},
      {"b", 0, 1, {{"b1", MfType::kGbell, {0.5, 2.0, 0.5}}}}};
  spec.rules = {{{0, Rule::kDontCare}, {1.0, 0.0, 0.0}, "r1"}, {{1, 0}, {0.0, 2.0, 1.0}, "r2"}};
  const Model model(spec);
  Workspace ws(model);
  const std::vector<double> x{0.4, 0.9};
  const double w1 = Gauss(0.4, 0.3, 0.0);
  const double w2 = Gauss(0.4, 0.3, 1.0) * Gbell(0.9, 0.5, 2.0, 0.5);
  const double expected = (w1 * 0.4 + w2 * (2.0 * 0.9 + 1.0)) / (w1 + w2);
  EXPECT_NEAR(model.Evaluate(x, &ws), expected, 1e-14);
  std::vector<double> g(2);
  model.EvaluateWithGradient(x, g, &ws);
  const double h = 1e-6;
  EXPECT_NEAR(g[1],
              (model.Evaluate(std::vector<double>{0.4, 0.9 + h}, &ws) -
               model.Evaluate(std::vector<double>{0.4, 0.9 - h}, &ws)) /
                  (2 * h),
              1e-6);
}

TEST(AnfisModel, InvalidSpecsAreRejectedWithTheirLocation) {
  ModelSpec spec;
  spec.inputs = {{"a", 0, 1, {{"a1", MfType::kGbell, {0.0, 2.0, 0.5}}}}};
  spec.rules = {{{0}, {1.0, 0.0}, ""}};
  try {
    Model m(spec);
    FAIL() << "a zero-width MF was accepted";
  } catch (const AnfisError& e) {
    EXPECT_NE(std::string(e.what()).find("input 1 MF 1 ('a1')"), std::string::npos) << e.what();
  }
  spec.inputs[0].mfs[0].params = {0.5, 2.0, 0.5};
  spec.rules[0].antecedent = {3};
  EXPECT_THROW(Model{spec}, AnfisError);
  spec.rules[0].antecedent = {0};
  spec.rules[0].consequent = {1.0};
  EXPECT_THROW(Model{spec}, AnfisError);
  spec.rules[0].consequent = {1.0, NAN};
  EXPECT_THROW(Model{spec}, AnfisError);
  spec.rules[0].consequent = {1.0, 2.0};
  EXPECT_NO_THROW(Model{spec});
  spec.rules.clear();
  EXPECT_THROW(Model{spec}, AnfisError);
}

TEST(AnfisModel, SpecRoundTripIsExact) {
  std::mt19937_64 rng(77);
  const Model model = RandomModel(rng, 3, true, 3, 0, MfType::kGbell, true);
  const Model copy(model.ToSpec());
  EXPECT_EQ(std::vector<double>(model.premise_params().begin(), model.premise_params().end()),
            std::vector<double>(copy.premise_params().begin(), copy.premise_params().end()));
  EXPECT_EQ(std::vector<double>(model.consequents().begin(), model.consequents().end()),
            std::vector<double>(copy.consequents().begin(), copy.consequents().end()));
}

}  // namespace
}  // namespace cubreach::anfis
