#include "control/anfis/cluster_kernel.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

// Built for AVX2+FMA and for the baseline, dispatched at load time (GCC ifunc), where supported.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && \
    !defined(__SANITIZE_ADDRESS__)
#define CUBREACH_VECTOR_CLONES __attribute__((target_clones("arch=haswell", "default")))
#else
#define CUBREACH_VECTOR_CLONES
#endif

namespace cubreach::anfis::detail {

namespace {
constexpr int kBlock = 32;  // 8 AVX2 vectors: enough independent chains to hide FMA latency

// Cody–Waite range reduction x = k ln 2 + r, |r| ≤ ln2/2, then a degree-13 Taylor polynomial
// (truncation error < 1e-17 relative) and 2^k built in the exponent bits. Branch-free so that it
// vectorises.
// kClamp: handle x < −708 (0 result); without it x must be ≥ −708 (no compare, so it vectorises).
template <bool kClamp>
inline double ExpCore(double x) {
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  // Adding 1.5·2^52 rounds to the nearest integer and leaves it in the low mantissa bits.
  constexpr double kMagic = 6755399441055744.0;
  const double xc = kClamp ? std::max(x, -708.0) : x;
  const double v = xc * kLog2e + kMagic;
  const double kf = v - kMagic;
  const double r = (xc - kf * kLn2Hi) - kf * kLn2Lo;
  double p = 1.0 / 6227020800.0;  // 1/13!
  p = p * r + 1.0 / 479001600.0;
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  std::int64_t v_bits;
  std::int64_t magic_bits;
  std::memcpy(&v_bits, &v, sizeof v);
  std::memcpy(&magic_bits, &kMagic, sizeof kMagic);
  const std::int64_t bits = (v_bits - magic_bits + 1023) << 52;  // 2^k, k ≥ −1022
  double scale;
  std::memcpy(&scale, &bits, sizeof scale);
  const double y = p * scale;
  if constexpr (kClamp) return x >= -708.0 ? y : 0.0;
  return y;
}
}  // namespace

double ExpNonPositive(double x) {
  return ExpCore<true>(x);
}

namespace {
template <bool kClamp>
CUBREACH_VECTOR_CLONES double KernelRow(const double* cols, std::size_t stride, std::size_t count,
                                        int dims, const double* centre, const double* mult,
                                        double* out) {
  double sum = 0.0;
  double lane_sum[kBlock] = {};
  std::size_t p = 0;
  for (; p + kBlock <= count; p += kBlock) {
    double d2[kBlock] = {};
    for (int k = 0; k < dims; ++k) {
      const double* col = cols + static_cast<std::size_t>(k) * stride + p;
      const double c = centre[k];
      const double m = mult[k];
      for (int l = 0; l < kBlock; ++l) {
        const double t = (col[l] - c) * m;
        d2[l] += t * t;
      }
    }
    double e[kBlock];
    for (int l = 0; l < kBlock; ++l) e[l] = ExpCore<kClamp>(-4.0 * d2[l]);
    for (int l = 0; l < kBlock; ++l) lane_sum[l] += e[l];
    if (out != nullptr) {
      for (int l = 0; l < kBlock; ++l) out[p + static_cast<std::size_t>(l)] = e[l];
    }
  }
  for (; p < count; ++p) {
    double d2 = 0.0;
    for (int k = 0; k < dims; ++k) {
      const double t = (cols[static_cast<std::size_t>(k) * stride + p] - centre[k]) * mult[k];
      d2 += t * t;
    }
    const double e = ExpCore<kClamp>(-4.0 * d2);
    sum += e;
    if (out != nullptr) out[p] = e;
  }
  for (int l = 0; l < kBlock; ++l) sum += lane_sum[l];
  return sum;
}

}  // namespace

double GaussianKernelRow(const double* cols, std::size_t stride, std::size_t count, int dims,
                         const double* centre, const double* mult, double* out) {
  // Points and centres lie in the unit box, so 4 Σ_k m_k² bounds the exponent: when it cannot
  // reach −708 the branch-free (vectorised) exponential is used.
  double bound = 0.0;
  for (int k = 0; k < dims; ++k) bound += 4.0 * mult[k] * mult[k];
  return bound <= 700.0 ? KernelRow<false>(cols, stride, count, dims, centre, mult, out)
                        : KernelRow<true>(cols, stride, count, dims, centre, mult, out);
}

void GaussianKernelSums(const double* cols, std::size_t stride, std::size_t count, int dims,
                        const double* centres, int num_centres, const double* mult, double* sums) {
  constexpr std::size_t kPointBlock = 512;  // 512 points × ≤ 16 dims × 8 B stays in L1/L2
  for (int c = 0; c < num_centres; ++c) sums[c] = 0.0;
  for (std::size_t p0 = 0; p0 < count; p0 += kPointBlock) {
    const std::size_t n = std::min(kPointBlock, count - p0);
    for (int c = 0; c < num_centres; ++c) {
      sums[c] += GaussianKernelRow(
          cols + p0, stride, n, dims,
          centres + static_cast<std::size_t>(c) * static_cast<std::size_t>(dims), mult, nullptr);
    }
  }
}

}  // namespace cubreach::anfis::detail

namespace cubreach::anfis::detail {

CUBREACH_VECTOR_CLONES
void GramLowerUpdate(const double* a, std::size_t ld, std::size_t rows, std::size_t cols, double* g,
                     std::size_t ldg) {
  // GCC/Clang vector extension: four doubles, one AVX2 register (two SSE2 ones in the baseline).
  typedef double V4 __attribute__((vector_size(32)));
  for (std::size_t c = 0; c < cols; c += 2) {
    const double* c0 = a + c * ld;
    const double* c1 = c0 + ld;
    for (std::size_t r = c - c % 4; r < cols; r += 4) {
      const double* r0 = a + r * ld;
      V4 acc[4][2] = {};
      for (std::size_t s = 0; s < rows; s += 4) {
        V4 x0;
        std::memcpy(&x0, r0 + s, sizeof x0);
        V4 x1;
        std::memcpy(&x1, r0 + ld + s, sizeof x1);
        V4 x2;
        std::memcpy(&x2, r0 + 2 * ld + s, sizeof x2);
        V4 x3;
        std::memcpy(&x3, r0 + 3 * ld + s, sizeof x3);
        V4 y0;
        std::memcpy(&y0, c0 + s, sizeof y0);
        V4 y1;
        std::memcpy(&y1, c1 + s, sizeof y1);
        acc[0][0] += x0 * y0;
        acc[1][0] += x1 * y0;
        acc[2][0] += x2 * y0;
        acc[3][0] += x3 * y0;
        acc[0][1] += x0 * y1;
        acc[1][1] += x1 * y1;
        acc[2][1] += x2 * y1;
        acc[3][1] += x3 * y1;
      }
      for (std::size_t i = 0; i < 4; ++i) {
        for (std::size_t j = 0; j < 2; ++j) {
          const V4& v = acc[i][j];
          g[(c + j) * ldg + r + i] += (v[0] + v[1]) + (v[2] + v[3]);
        }
      }
    }
  }
}

}  // namespace cubreach::anfis::detail
