#pragma once

/// @file
/// A short history of joint readings, to know where the joints were when a camera frame was
/// captured (vision results arrive tens of milliseconds after their capture). Fixed ring,
/// real-time safe.

#include <algorithm>
#include <array>
#include <cstdint>

#include <Eigen/Core>

namespace cubreach::control {

/// Copyable value type; one thread.
template <int N, int Capacity = 512>
class JointHistory {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  void Clear() {
    head_ = 0;
    count_ = 0;
  }
  bool empty() const { return count_ == 0; }

  /// Records `q` read at `t_ns`; a stamp not newer than the newest replaces it.
  void Record(std::int64_t t_ns, const Vector& q) {
    if (count_ > 0) {
      Sample& newest = at(count_ - 1);
      if (t_ns <= newest.t_ns) {
        newest.q = q;
        return;
      }
    }
    samples_[static_cast<std::size_t>(head_)] = {t_ns, q};
    head_ = (head_ + 1) % Capacity;
    if (count_ < Capacity) ++count_;
  }

  /// The joints at `t_ns`, interpolated (clamped to the ends of the history); false when empty.
  bool At(std::int64_t t_ns, Vector* q) const {
    if (count_ == 0) return false;
    if (t_ns <= at(0).t_ns) {
      *q = at(0).q;
      return true;
    }
    if (t_ns >= at(count_ - 1).t_ns) {
      *q = at(count_ - 1).q;
      return true;
    }
    int lo = 0, hi = count_ - 1;
    while (hi - lo > 1) {
      const int mid = (lo + hi) / 2;
      if (at(mid).t_ns <= t_ns) {
        lo = mid;
      } else {
        hi = mid;
      }
    }
    const Sample& a = at(lo);
    const Sample& b = at(hi);
    const double f = static_cast<double>(t_ns - a.t_ns) /
                     static_cast<double>(std::max<std::int64_t>(1, b.t_ns - a.t_ns));
    *q = a.q + f * (b.q - a.q);
    return true;
  }

 private:
  struct Sample {
    std::int64_t t_ns{0};
    Vector q{Vector::Zero()};
  };
  // k = 0 oldest … count_ − 1 newest.
  Sample& at(int k) {
    return samples_[static_cast<std::size_t>((head_ - count_ + k + 2 * Capacity) % Capacity)];
  }
  const Sample& at(int k) const {
    return samples_[static_cast<std::size_t>((head_ - count_ + k + 2 * Capacity) % Capacity)];
  }

  std::array<Sample, Capacity> samples_{};
  int head_{0};
  int count_{0};
};

}  // namespace cubreach::control
