// The vectorised kernels against the C library and against plain loops: accuracy over the
// ranges inference meets, and the special inputs that must fall back to std::pow's conventions.

#include "control/anfis/vector_kernels.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace cubreach::anfis::detail {
namespace {

TEST(VectorKernels, PowBatchIsWithinAFewUlpOfStdPow) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> log10_t(-300.0, 300.0), exponent(-4.0, 12.0);
  const int n = 20001;  // odd: the vector loop's tail runs too
  std::vector<double> t(n), b(n), out(n);
  for (int i = 0; i < n; ++i) {
    t[i] = std::pow(10.0, log10_t(rng));
    b[i] = exponent(rng);
  }
  PowBatch(t.data(), b.data(), out.data(), n);
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    const double expected = std::pow(t[i], b[i]);
    if (expected == 0.0 || std::isinf(expected)) {
      EXPECT_EQ(out[i], expected) << t[i] << "^" << b[i];
      continue;
    }
    if (b[i] * std::log(t[i]) < -708.0) {  // below the normal range: flushed to 0
      EXPECT_EQ(out[i], 0.0) << t[i] << "^" << b[i];
      continue;
    }
    // exp(b ln t) loses |b ln t| ulp of ln t's rounding: allow that plus a few ulp.
    const double allowed = (4.0 + std::fabs(b[i] * std::log(t[i]))) * 2.3e-16;
    const double rel = std::fabs(out[i] / expected - 1.0);
    worst = std::max(worst, rel / allowed);
    EXPECT_LE(rel, allowed) << t[i] << "^" << b[i];
  }
  std::printf("PowBatch: worst error %.2f of the allowance\n", worst);
}

TEST(VectorKernels, PowBatchKeepsStdPowsSpecialCases) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> t{0.0, 0.0, 0.0, 4.9e-324, 1e-310, inf,
                              inf, nan, 1.0, 1e300,    1e-300, 2.0};
  const std::vector<double> b{2.0, 0.0, -1.0, 0.5, 2.0, 2.0, -2.0, 1.0, nan, 3.0, 3.0, 1024.5};
  std::vector<double> out(t.size());
  PowBatch(t.data(), b.data(), out.data(), static_cast<int>(t.size()));
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double expected = std::pow(t[i], b[i]);
    if (std::isnan(expected)) {
      EXPECT_TRUE(std::isnan(out[i])) << t[i] << "^" << b[i];
    } else {
      EXPECT_EQ(out[i], expected) << t[i] << "^" << b[i];
    }
  }
}

TEST(VectorKernels, ExpBatchMatchesStdExpAndFlushesBelowTheRange) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> arg(-745.0, 0.0);
  const int n = 4097;
  std::vector<double> v(n), x(n);
  for (int i = 0; i < n; ++i) v[i] = x[i] = arg(rng);
  v[0] = x[0] = 0.0;
  v[1] = x[1] = -1e-300;
  ExpNonPositiveBatch(v.data(), n);
  for (int i = 0; i < n; ++i) {
    if (x[i] < -708.0) {
      EXPECT_EQ(v[i], 0.0) << x[i];
    } else {
      EXPECT_NEAR(v[i], std::exp(x[i]), 4.5e-16 * std::exp(x[i])) << x[i];
    }
  }
  EXPECT_EQ(v[0], 1.0);
  EXPECT_EQ(v[1], 1.0);
}

}  // namespace
}  // namespace cubreach::anfis::detail
