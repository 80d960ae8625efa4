#include "control/anfis/vector_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

// Built for AVX2+FMA and for the baseline, dispatched at load time (GCC ifunc), where supported.
// x86-64-v3 (AVX2, FMA, BMI2...) is dispatched on the CPU's features; "arch=haswell" would be
// dispatched on the CPU model, and so never taken on AMD or on later Intel cores.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && \
    !defined(__SANITIZE_ADDRESS__)
#define CUBREACH_VECTOR_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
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

CUBREACH_VECTOR_CLONES void ExpNonPositiveBatch(double* v, int count) {
  for (int i = 0; i < count; ++i) v[i] = ExpCore<true>(v[i]);
}

namespace {
// ln t for a positive normal t: t = 2^e·m with m in [√½, √2), ln m = 2 atanh(s) with
// s = (m − 1)/(m + 1), |s| ≤ 0.172, summed to s²¹¹ (truncation < 1e-18). Branch-free.
inline double LogPositiveNormal(double t) {
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kSqrt2 = 1.4142135623730951;
  constexpr double kTwo52 = 4503599627370496.0;
  std::uint64_t bits;
  std::memcpy(&bits, &t, sizeof bits);
  // The biased exponent as a double, without an int64 → double conversion (none in AVX2).
  const std::uint64_t e_bits = (bits >> 52) | 0x4330000000000000ULL;
  double e;
  std::memcpy(&e, &e_bits, sizeof e);
  e -= kTwo52 + 1023.0;
  const std::uint64_t m_bits = (bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL;
  double m;
  std::memcpy(&m, &m_bits, sizeof m);
  const bool high = m > kSqrt2;
  m = high ? 0.5 * m : m;
  e = high ? e + 1.0 : e;
  const double s = (m - 1.0) / (m + 1.0);
  const double z = s * s;
  double p = 1.0 / 23.0;
  p = p * z + 1.0 / 21.0;
  p = p * z + 1.0 / 19.0;
  p = p * z + 1.0 / 17.0;
  p = p * z + 1.0 / 15.0;
  p = p * z + 1.0 / 13.0;
  p = p * z + 1.0 / 11.0;
  p = p * z + 1.0 / 9.0;
  p = p * z + 1.0 / 7.0;
  p = p * z + 1.0 / 5.0;
  p = p * z + 1.0 / 3.0;
  const double log_m = 2.0 * s + 2.0 * s * z * p;
  return e * kLn2Hi + (e * kLn2Lo + log_m);
}
}  // namespace

CUBREACH_VECTOR_CLONES void PowBatch(const double* t, const double* b, double* out, int count) {
  constexpr double kMinNormal = 2.2250738585072014e-308;
  constexpr double kMaxFinite = 1.7976931348623157e308;
  constexpr double kExpMax = 709.0;  // exp(709) < DBL_MAX; above, std::pow decides
  auto special = [&](int i, double y) {
    return !(t[i] >= kMinNormal && t[i] <= kMaxFinite) || !(y <= kExpMax);  // y NaN too
  };
  // Bitwise & and |, not && and ||: no branches, so that the loop vectorises.
  int any_special = 0;
  for (int i = 0; i < count; ++i) {
    const bool normal = (t[i] >= kMinNormal) & (t[i] <= kMaxFinite);
    const double y = b[i] * LogPositiveNormal(normal ? t[i] : 1.0);
    any_special |= static_cast<int>(!normal) | static_cast<int>(!(y <= kExpMax));
    out[i] = ExpCore<true>(std::min(y, kExpMax));
  }
  if (any_special != 0) {  // rare: x at a bell's centre, or far out on a steep one
    for (int i = 0; i < count; ++i) {
      const bool normal = t[i] >= kMinNormal && t[i] <= kMaxFinite;
      if (special(i, b[i] * LogPositiveNormal(normal ? t[i] : 1.0))) out[i] = std::pow(t[i], b[i]);
    }
  }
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

namespace {
// GCC/Clang vector extension: four doubles, one AVX2 register (two SSE2 ones in the baseline).
typedef double V4 __attribute__((vector_size(32)));
// The same, for unaligned loads and stores straight from the matrices. (A memcpy into an
// array of V4 went through the stack in halves, and the stalls on it cost a factor of two.)
// Declared with the type, not auto: deduction drops the alignment attribute.
typedef double V4Unaligned __attribute__((vector_size(32), aligned(8), may_alias));

// G[c..c+3][r..r+4M) += Σ_s A[s][c+k] · A[s][r..r+4M): an outer-product tile held in 4·M
// registers while the samples stream by (4 broadcasts and M loads per 4·M FMAs), so the kernel
// runs at the FMA units' rate rather than at the caches'. Inlined into each clone.
template <int M>
[[gnu::always_inline]] inline void GramTile(const double* a, std::size_t lda, std::size_t rows,
                                            std::size_t c, std::size_t r, double* g,
                                            std::size_t ldg) {
  V4 acc[4][M] = {};
  for (std::size_t s = 0; s < rows; ++s) {
    const double* row = a + s * lda;
    const V4Unaligned* x = reinterpret_cast<const V4Unaligned*>(row + r);
    for (int k = 0; k < 4; ++k) {
      const double b = row[c + static_cast<std::size_t>(k)];
      for (int m = 0; m < M; ++m) acc[k][m] += b * x[m];
    }
  }
  for (int k = 0; k < 4; ++k) {
    V4Unaligned* out =
        reinterpret_cast<V4Unaligned*>(g + (c + static_cast<std::size_t>(k)) * ldg + r);
    for (int m = 0; m < M; ++m) out[m] += acc[k][m];
  }
}
}  // namespace

CUBREACH_VECTOR_CLONES
void GramLowerUpdate(const double* a, std::size_t lda, std::size_t rows, std::size_t cols,
                     double* g, std::size_t ldg) {
  for (std::size_t c = 0; c < cols; c += 4) {
    std::size_t r = c;
    for (; r + 12 <= cols; r += 12) GramTile<3>(a, lda, rows, c, r, g, ldg);
    if (r + 8 <= cols) {
      GramTile<2>(a, lda, rows, c, r, g, ldg);
      r += 8;
    }
    if (r + 4 <= cols) GramTile<1>(a, lda, rows, c, r, g, ldg);
  }
}

}  // namespace cubreach::anfis::detail
