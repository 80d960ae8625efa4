#pragma once

/// @file
/// The two premise membership functions of ANFIS, with the analytic derivatives the toolbox
/// uses (`fisMfDerivative` in the MathWorks Fuzzy Logic Toolbox), written in terms of log μ so
/// that the product T-norm's derivatives never divide by a membership value.

#include <cmath>
#include <cstdint>
#include <string_view>

namespace cubreach::anfis {

/// A premise membership function type. The numeric values are part of the model-file format.
enum class MfType : std::uint8_t {
  kGbell = 0,  ///< generalised bell, MATLAB `gbellmf` [a b c]
  kGauss = 1,  ///< Gaussian, MATLAB `gaussmf` [sigma c]
};

/// "gbell" or "gauss".
std::string_view MfTypeName(MfType type);

/// Number of parameters of a membership function of this type (3 for gbell, 2 for gauss).
constexpr int NumMfParams(MfType type) {
  return type == MfType::kGbell ? 3 : 2;
}

/// Generalised bell μ = 1 / (1 + |(x − c)/a|^{2b}). The power is taken of the squared ratio
/// (`pow(r·r, b)`, as the toolbox does), so non-integer b never meets a negative base.
inline double Gbell(double x, double a, double b, double c) {
  const double r = (x - c) / a;
  return 1.0 / (1.0 + std::pow(r * r, b));
}

/// Gaussian μ = exp(−(x − c)² / (2σ²)).
inline double Gauss(double x, double sigma, double c) {
  const double d = (x - c) / sigma;
  return std::exp(-0.5 * d * d);
}

/// Partial derivatives of log μ for one membership function at one x. Multiplying by μ gives
/// the derivatives of μ itself (∂μ/∂θ = μ · ∂ log μ/∂θ).
struct LogMfDerivatives {
  double mu{0.0};        ///< μ(x)
  double d_params[3]{};  ///< ∂ log μ / ∂(a, b, c) for gbell, ∂ log μ / ∂(σ, c) for gauss
  double d_x{0.0};       ///< ∂ log μ / ∂x
};

/// gbell, with the toolbox's special cases: at x = c the derivatives with respect to b, c and x
/// are 0 (the formulas hold 0·∞ there); at x = c + a, ln|r| = 0 so ∂/∂b is 0 as well.
///   ∂ log μ/∂a = (2b/a)(1 − μ),  ∂ log μ/∂b = −2 ln|r| (1 − μ),  ∂ log μ/∂c = (2b/(x − c))(1 − μ),
///   ∂ log μ/∂x = −∂ log μ/∂c.
inline LogMfDerivatives GbellLogDerivatives(double x, double a, double b, double c) {
  LogMfDerivatives out;
  const double dx = x - c;
  const double r = dx / a;
  const double mu = 1.0 / (1.0 + std::pow(r * r, b));
  const double one_minus_mu = 1.0 - mu;
  out.mu = mu;
  out.d_params[0] = 2.0 * b / a * one_minus_mu;
  if (dx == 0.0) return out;
  out.d_params[1] = (r == 1.0 || r == -1.0) ? 0.0 : -2.0 * std::log(std::fabs(r)) * one_minus_mu;
  out.d_params[2] = 2.0 * b / dx * one_minus_mu;
  out.d_x = -out.d_params[2];
  return out;
}

/// gauss: ∂ log μ/∂σ = (x − c)²/σ³, ∂ log μ/∂c = (x − c)/σ², ∂ log μ/∂x = −(x − c)/σ².
inline LogMfDerivatives GaussLogDerivatives(double x, double sigma, double c) {
  LogMfDerivatives out;
  const double dx = x - c;
  const double inv_s2 = 1.0 / (sigma * sigma);
  out.mu = std::exp(-0.5 * dx * dx * inv_s2);
  out.d_params[0] = dx * dx * inv_s2 / sigma;
  out.d_params[1] = dx * inv_s2;
  out.d_x = -out.d_params[1];
  return out;
}

}  // namespace cubreach::anfis
