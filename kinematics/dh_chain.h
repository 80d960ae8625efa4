#pragma once

/// @file
/// Serial chains described by standard (distal) Denavit–Hartenberg parameters, as iKin
/// describes the iCub: H = H0 · A_0(q_0) · … · A_{N-1}(q_{N-1}) · HN.

#include <span>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace cubreach::kinematics {

/// Most links any chain here has (the iCub arm has 10, the eye 8); bounds the fixed-size
/// Jacobian storage so that the real-time path never allocates.
inline constexpr int kMaxLinks = 12;

/// 3 × N positional Jacobian, stored in place (no heap) for N ≤ kMaxLinks.
using PositionJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxLinks>;
/// 6 × N geometric Jacobian (rows: linear velocity, then angular velocity), stored in place.
using GeometricJacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxLinks>;

/// One revolute link, iKin's `iKinLink(A, D, Alpha, Offset, Min, Max)`: θ = q + offset and
///   A(q) = Rz(θ) · Tz(d) · Tx(a) · Rx(α).
struct DhLink {
  std::string name;          ///< the joint's name, e.g. "r_shoulder_pitch"
  double a{0.0};             ///< [m]
  double d{0.0};             ///< [m]
  double alpha{0.0};         ///< [rad]
  double offset{0.0};        ///< [rad], added to the joint angle
  double min_position{0.0};  ///< [rad], joint limit (the chain's, not a board's)
  double max_position{0.0};  ///< [rad]
};

/// A fixed serial chain of revolute links. Copyable; every query is const, allocation-free
/// and thread-safe, so one chain may be shared by a simulator, a controller and a test.
///
/// Frames: frame −1 is the base H0 (the frame of the first joint axis, z_{-1}); frame i
/// (0 ≤ i < N) is the frame after link i, H0·A_0·…·A_i; the end frame is frame N−1 followed
/// by HN. Joint i rotates about the z axis of frame i−1.
class DhChain {
 public:
  DhChain() = default;
  /// Throws std::invalid_argument when there are more than kMaxLinks links or a link's limits
  /// are inverted.
  DhChain(std::string name, const Eigen::Isometry3d& H0, std::vector<DhLink> links,
          const Eigen::Isometry3d& HN = Eigen::Isometry3d::Identity());

  const std::string& name() const { return name_; }
  int num_links() const { return static_cast<int>(links_.size()); }
  const DhLink& link(int i) const { return links_.at(static_cast<std::size_t>(i)); }
  const std::vector<DhLink>& links() const { return links_; }
  const Eigen::Isometry3d& H0() const { return H0_; }
  const Eigen::Isometry3d& HN() const { return HN_; }

  /// A_i(q): the transform of link `link` at joint angle q.
  static Eigen::Isometry3d LinkTransform(const DhLink& link, double q);

  /// Pose of frame `frame` (−1 … N−1, or N for the end frame, HN included) in the root
  /// frame. `q` holds one angle per link (all N of them). Throws std::out_of_range for a bad
  /// frame or size; use the span overloads below in real-time code.
  Eigen::Isometry3d FramePose(std::span<const double> q, int frame) const;
  /// Pose of the end frame (HN included) in the root frame.
  Eigen::Isometry3d EndPose(std::span<const double> q) const { return FramePose(q, num_links()); }

  /// Fills `frames` (size N + 2) with frame −1 … N: frames[0] = H0, frames[i+1] = frame i,
  /// frames[N+1] = end frame. Real-time safe; returns false on a size mismatch.
  bool AllFramePoses(std::span<const double> q, std::span<Eigen::Isometry3d> frames) const;

  /// Jacobian of the root-frame position of a point fixed in frame `frame` (coordinates
  /// `p_frame` in that frame; frame N = end frame) with respect to all N joint angles. Columns
  /// of joints after `frame` are zero. Real-time safe; returns false on bad sizes.
  bool PointJacobian(std::span<const double> q, const Eigen::Vector3d& p_frame, int frame,
                     PositionJacobian* J) const;
  /// Geometric Jacobian of the end frame's origin and orientation (6 × N), in the root frame.
  bool EndJacobian(std::span<const double> q, GeometricJacobian* J) const;

  /// True when every q_i is within [min_position, max_position] (+ tolerance).
  bool WithinLimits(std::span<const double> q, double tolerance = 0.0) const;
  /// Clamps every q_i into its limits, in place.
  void ClampToLimits(std::span<double> q) const;

 private:
  bool ValidFrame(int frame) const { return frame >= -1 && frame <= num_links(); }

  std::string name_;
  Eigen::Isometry3d H0_{Eigen::Isometry3d::Identity()};
  Eigen::Isometry3d HN_{Eigen::Isometry3d::Identity()};
  std::vector<DhLink> links_;
};

}  // namespace cubreach::kinematics
