#pragma once

/// @file
/// The vectorised inner loops of ANFIS: the O(N²) kernel sums of subtractive clustering, the
/// Gram update of the consequent least squares, and the exp and pow of the membership
/// functions at inference. Separate so that they can be compiled for the widest vector unit
/// the CPU has (chosen at run time) without touching any other code.

#include <cstddef>

namespace cubreach::anfis::detail {

/// exp(x) for x ≤ 0, within 2 ulp of std::exp; 0 below −708 (where exp(x) < 3.1e-308).
double ExpNonPositive(double x);

/// v[i] = ExpNonPositive(v[i]) for i < count (each v[i] ≤ 0).
void ExpNonPositiveBatch(double* v, int count);

/// out[i] = t[i]^b[i] for i < count, as exp(b ln t) (a few ulp of b·ln t from std::pow; 0 where
/// b ln t < −708, i.e. below the normal range); t = 0, subnormal, infinite, NaN or negative,
/// and results beyond exp(709), take std::pow's result. `out` must not
/// overlap `t` or `b`.
void PowBatch(const double* t, const double* b, double* out, int count);

/// Writes out[p] = exp(−4 Σ_k ((cols[k·stride + p] − centre[k]) · mult[k])²) for p < count and
/// returns Σ_p out[p]. `out` may be null (then only the sum is returned).
double GaussianKernelRow(const double* cols, std::size_t stride, std::size_t count, int dims,
                         const double* centre, const double* mult, double* out);

/// For each of `num_centres` centres (row-major, `dims` each) writes sums[c] = Σ_p of the row
/// above. Points are visited in cache-sized blocks shared by all centres, so the columns are
/// streamed from memory once per call instead of once per centre.
void GaussianKernelSums(const double* cols, std::size_t stride, std::size_t count, int dims,
                        const double* centres, int num_centres, const double* mult, double* sums);

}  // namespace cubreach::anfis::detail

namespace cubreach::anfis::detail {

/// G += AᵀA for a row-major block A (`rows` × `cols`, one sample per row, row stride `lda`), G
/// column-major `ldg` × `ldg`. `cols` must be a multiple of 4, padded with zeros by the caller.
/// Only entries with row ≥ column (the lower triangle, in tiles of 4 columns that may spill into
/// the upper one) are meaningful.
void GramLowerUpdate(const double* a, std::size_t lda, std::size_t rows, std::size_t cols,
                     double* g, std::size_t ldg);

}  // namespace cubreach::anfis::detail
