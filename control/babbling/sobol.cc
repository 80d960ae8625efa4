#include "control/babbling/sobol.h"

#include <bit>
#include <stdexcept>
#include <string>

namespace cubreach::control {

namespace {

// One row of the Joe–Kuo table for dimension d ≥ 2: degree s of the primitive polynomial, its
// coefficients a (the inner s − 1 bits), and the initial direction integers m_1 … m_s.
struct JoeKuoRow {
  int s;
  std::uint32_t a;
  std::array<std::uint32_t, 8> m;
};

// new-joe-kuo-6.21201, dimensions 2 … 16 (d, s, a, m_i as published).
constexpr std::array<JoeKuoRow, SobolSequence::kMaxDimensions - 1> kJoeKuo{{
    {1, 0, {1}},                    // d = 2
    {2, 1, {1, 3}},                 // d = 3
    {3, 1, {1, 3, 1}},              // d = 4
    {3, 2, {1, 1, 1}},              // d = 5
    {4, 1, {1, 1, 3, 3}},           // d = 6
    {4, 4, {1, 3, 5, 13}},          // d = 7
    {5, 2, {1, 1, 5, 5, 17}},       // d = 8
    {5, 4, {1, 1, 5, 5, 5}},        // d = 9
    {5, 7, {1, 1, 7, 11, 19}},      // d = 10
    {5, 11, {1, 1, 5, 1, 1}},       // d = 11
    {5, 13, {1, 1, 1, 3, 11}},      // d = 12
    {5, 14, {1, 3, 5, 5, 31}},      // d = 13
    {6, 1, {1, 3, 3, 9, 7, 49}},    // d = 14
    {6, 13, {1, 1, 1, 15, 21, 21}}, // d = 15
    {6, 16, {1, 3, 1, 13, 27, 49}}, // d = 16
}};

constexpr int kB = SobolSequence::kBits;

}  // namespace

SobolSequence::SobolSequence(int dimensions) : dimensions_(dimensions) {
  if (dimensions < 1 || dimensions > kMaxDimensions) {
    throw std::invalid_argument("SobolSequence: dimensions must be in [1, " +
                                std::to_string(kMaxDimensions) + "], got " +
                                std::to_string(dimensions));
  }
  // Dimension 1: V_k = 2^(B − k), the van der Corput sequence.
  for (int k = 0; k < kB; ++k) direction_[0][static_cast<std::size_t>(k)] = 1u << (kB - 1 - k);
  for (int d = 1; d < dimensions; ++d) {
    const JoeKuoRow& row = kJoeKuo[static_cast<std::size_t>(d - 1)];
    auto& v = direction_[static_cast<std::size_t>(d)];
    const int s = row.s;
    for (int k = 0; k < s && k < kB; ++k) {
      v[static_cast<std::size_t>(k)] = row.m[static_cast<std::size_t>(k)] << (kB - 1 - k);
    }
    // V_k = V_{k−s} ⊕ (V_{k−s} >> s) ⊕ ⊕_{j=1}^{s−1} a_j V_{k−j}.
    for (int k = s; k < kB; ++k) {
      std::uint32_t value = v[static_cast<std::size_t>(k - s)] ^
                            (v[static_cast<std::size_t>(k - s)] >> s);
      for (int j = 1; j < s; ++j) {
        if (((row.a >> (s - 1 - j)) & 1u) != 0) value ^= v[static_cast<std::size_t>(k - j)];
      }
      v[static_cast<std::size_t>(k)] = value;
    }
  }
}

bool SobolSequence::Next(std::span<double> point) noexcept {
  if (point.size() < static_cast<std::size_t>(dimensions_)) return false;
  if (index_ >= (std::uint64_t{1} << kB)) return false;
  constexpr double kScale = 1.0 / 4294967296.0;  // 2^-32
  for (int d = 0; d < dimensions_; ++d) {
    point[static_cast<std::size_t>(d)] = static_cast<double>(state_[static_cast<std::size_t>(d)]) * kScale;
  }
  // Advance to point index_ + 1: xor in the direction number of the lowest zero bit of index_.
  const int c = std::countr_one(index_);
  if (c < kB) {
    for (int d = 0; d < dimensions_; ++d) {
      state_[static_cast<std::size_t>(d)] ^= direction_[static_cast<std::size_t>(d)][static_cast<std::size_t>(c)];
    }
  }
  ++index_;
  return true;
}

bool SobolSequence::Seek(std::uint64_t index) noexcept {
  if (index >= (std::uint64_t{1} << kB)) return false;
  // The Gray-code point i is the xor of the direction numbers of the set bits of gray(i).
  const std::uint64_t gray = index ^ (index >> 1);
  for (int d = 0; d < dimensions_; ++d) {
    std::uint32_t x = 0;
    for (int k = 0; k < kB; ++k) {
      if (((gray >> k) & 1u) != 0) x ^= direction_[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
    }
    state_[static_cast<std::size_t>(d)] = x;
  }
  index_ = index;
  return true;
}

}  // namespace cubreach::control
