#pragma once

/// @file
/// Sobol' low-discrepancy points in the unit hypercube, with the direction numbers of Joe and
/// Kuo ("new-joe-kuo-6.21201", S. Joe and F. Y. Kuo, Constructing Sobol sequences with better
/// two-dimensional projections, SIAM J. Sci. Comput. 30, 2635–2654, 2008), generated in Gray-code
/// order as in Joe and Kuo's reference generator (Bratley and Fox, ACM TOMS 659): point i+1 is
/// point i with the direction number of the lowest zero bit of i xor-ed in, so each point costs
/// one xor per dimension and no allocation.
///
/// Why Sobol' for babbling: any prefix of 2^m points fills every one-dimensional projection of the
/// joint box exactly evenly, and low-dimensional projections nearly so, so an interrupted session
/// has covered the box as evenly as its length allows and a resumed one continues the same
/// sequence from its index.

#include <array>
#include <cstdint>
#include <span>

namespace cubreach::control {

/// Not thread-safe; copyable (the state is a few hundred bytes, no heap).
class SobolSequence {
 public:
  /// Dimensions supported (the first is the van der Corput sequence, the others take the first
  /// rows of the Joe–Kuo table).
  static constexpr int kMaxDimensions = 16;
  /// Bits of resolution: points are multiples of 2^-kBits, and at most 2^kBits points exist.
  static constexpr int kBits = 32;

  /// The first point (index 0) is the origin, as in Joe and Kuo's generator; `dimensions` in
  /// [1, kMaxDimensions] (std::invalid_argument otherwise).
  explicit SobolSequence(int dimensions);

  int dimensions() const { return dimensions_; }
  /// Index of the point the next call to Next() returns.
  std::uint64_t index() const { return index_; }

  /// Writes point index() into `point` (first dimensions() entries) and advances. Real-time
  /// safe. Returns false (writing nothing) once all 2^kBits points are used or when `point` is
  /// too short.
  bool Next(std::span<double> point) noexcept;

  /// Positions the sequence so that Next() returns point `index` (O(kBits · dimensions)), e.g.
  /// to resume an interrupted babbling session. Returns false for an index ≥ 2^kBits.
  bool Seek(std::uint64_t index) noexcept;

 private:
  int dimensions_{0};
  std::uint64_t index_{0};
  std::array<std::array<std::uint32_t, kBits>, kMaxDimensions> direction_{};
  std::array<std::uint32_t, kMaxDimensions> state_{};
};

}  // namespace cubreach::control
