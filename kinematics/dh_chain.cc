#include "kinematics/dh_chain.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::kinematics {

DhChain::DhChain(std::string name, const Eigen::Isometry3d& H0, std::vector<DhLink> links,
                 const Eigen::Isometry3d& HN)
    : name_(std::move(name)), H0_(H0), HN_(HN), links_(std::move(links)) {
  if (links_.size() > static_cast<std::size_t>(kMaxLinks)) {
    throw std::invalid_argument(
        fmt::format("chain '{}': {} links, at most {} supported", name_, links_.size(), kMaxLinks));
  }
  for (const DhLink& l : links_) {
    if (!(l.min_position <= l.max_position)) {
      throw std::invalid_argument(fmt::format("chain '{}': link '{}' has min {} > max {}", name_,
                                              l.name, l.min_position, l.max_position));
    }
  }
}

Eigen::Isometry3d DhChain::LinkTransform(const DhLink& link, double q) {
  const double theta = q + link.offset;
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(link.alpha), sa = std::sin(link.alpha);
  Eigen::Isometry3d A;
  Eigen::Matrix4d& m = A.matrix();
  m << ct, -st * ca, st * sa, link.a * ct,  //
      st, ct * ca, -ct * sa, link.a * st,   //
      0.0, sa, ca, link.d,                  //
      0.0, 0.0, 0.0, 1.0;
  return A;
}

Eigen::Isometry3d DhChain::FramePose(std::span<const double> q, int frame) const {
  if (q.size() != links_.size()) {
    throw std::out_of_range(fmt::format("chain '{}': {} joint angles given, {} expected", name_,
                                        q.size(), links_.size()));
  }
  if (!ValidFrame(frame)) {
    throw std::out_of_range(fmt::format("chain '{}': no frame {}", name_, frame));
  }
  Eigen::Isometry3d H = H0_;
  const int last = std::min(frame, num_links() - 1);
  for (int i = 0; i <= last; ++i) {
    H = H * LinkTransform(links_[static_cast<std::size_t>(i)], q[static_cast<std::size_t>(i)]);
  }
  if (frame == num_links()) H = H * HN_;
  return H;
}

bool DhChain::AllFramePoses(std::span<const double> q, std::span<Eigen::Isometry3d> frames) const {
  if (q.size() != links_.size() || frames.size() != links_.size() + 2) return false;
  frames[0] = H0_;
  for (std::size_t i = 0; i < links_.size(); ++i) {
    frames[i + 1] = frames[i] * LinkTransform(links_[i], q[i]);
  }
  frames[links_.size() + 1] = frames[links_.size()] * HN_;
  return true;
}

bool DhChain::PointJacobian(std::span<const double> q, const Eigen::Vector3d& p_frame, int frame,
                            PositionJacobian* J) const {
  if (q.size() != links_.size() || !ValidFrame(frame) || frame < 0 || J == nullptr) return false;
  const std::size_t n = links_.size();
  std::array<Eigen::Isometry3d, kMaxLinks + 2> storage;
  const std::span<Eigen::Isometry3d> frames(storage.data(), n + 2);
  AllFramePoses(q, frames);
  // frames[k + 1] is frame k; the end frame is frames[n + 1].
  const Eigen::Vector3d p = frames[static_cast<std::size_t>(frame) + 1] * p_frame;
  J->resize(3, static_cast<Eigen::Index>(n));
  J->setZero();
  // Joint i turns about z of frame i−1 (frames[i]); it moves the point only if i ≤ frame.
  const std::size_t moving = std::min(static_cast<std::size_t>(frame) + 1, n);
  for (std::size_t i = 0; i < moving; ++i) {
    const Eigen::Vector3d z = frames[i].linear().col(2);
    const Eigen::Vector3d o = frames[i].translation();
    J->col(static_cast<Eigen::Index>(i)) = z.cross(p - o);
  }
  return true;
}

bool DhChain::EndJacobian(std::span<const double> q, GeometricJacobian* J) const {
  if (q.size() != links_.size() || J == nullptr) return false;
  const std::size_t n = links_.size();
  std::array<Eigen::Isometry3d, kMaxLinks + 2> storage;
  const std::span<Eigen::Isometry3d> frames(storage.data(), n + 2);
  AllFramePoses(q, frames);
  const Eigen::Vector3d p = frames[n + 1].translation();
  J->resize(6, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d z = frames[i].linear().col(2);
    const Eigen::Vector3d o = frames[i].translation();
    J->block<3, 1>(0, static_cast<Eigen::Index>(i)) = z.cross(p - o);
    J->block<3, 1>(3, static_cast<Eigen::Index>(i)) = z;
  }
  return true;
}

bool DhChain::WithinLimits(std::span<const double> q, double tolerance) const {
  if (q.size() != links_.size()) return false;
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (!(q[i] >= links_[i].min_position - tolerance &&
          q[i] <= links_[i].max_position + tolerance)) {
      return false;
    }
  }
  return true;
}

void DhChain::ClampToLimits(std::span<double> q) const {
  const std::size_t n = std::min(q.size(), links_.size());
  for (std::size_t i = 0; i < n; ++i) {
    q[i] = std::clamp(q[i], links_[i].min_position, links_[i].max_position);
  }
}

}  // namespace cubreach::kinematics
