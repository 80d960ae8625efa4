#pragma once

/// @file
/// The O(N²) inner loop of subtractive clustering: Σ_p exp(−4 Σ_k ((x_pk − c_k) m_k)²) over
/// column-major points. Separate so that it can be compiled for the widest vector unit the
/// CPU has (chosen at run time) without touching any other code.

#include <cstddef>

namespace cubreach::anfis::detail {

/// exp(x) for x ≤ 0, within 2 ulp of std::exp; 0 below −708 (where exp(x) < 3.1e-308).
double ExpNonPositive(double x);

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

/// G += AᵀA for a column-major block A (`rows` × `cols`, leading dimension `ld`), G column-major
/// `ldg` × `ldg`. `rows` must be a multiple of 4 and `cols` a multiple of 4, both padded with
/// zeros by the caller. Only entries with row ≥ column (the lower triangle, in 4 × 2 tiles that
/// may spill into the upper one) are meaningful.
void GramLowerUpdate(const double* a, std::size_t ld, std::size_t rows, std::size_t cols, double* g,
                     std::size_t ldg);

}  // namespace cubreach::anfis::detail
