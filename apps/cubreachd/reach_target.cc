#include "apps/cubreachd/reach_target.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "core/bounded_file.h"

namespace cubreach::daemon {

namespace {
constexpr double kRadPerDeg = std::numbers::pi / 180.0;
}

PoseTargetFile LoadPoseTargetFile(const std::filesystem::path& file) {
  return config::LoadFile<PoseTargetFile>(file);
}

PoseTargetFile LoadRequestedPoseFile(const std::filesystem::path& targets_dir,
                                     const std::filesystem::path& name,
                                     std::filesystem::path* resolved) {
  const std::string text =
      files::ReadRegularFileBeneath(targets_dir, name, kMaxPoseFileBytes, resolved);
  return config::LoadString<PoseTargetFile>(text, resolved->string());
}

control::FeatureVector PoseFeaturesFromPoints(const std::filesystem::path& file,
                                              const PoseTargetFile& target,
                                              const hal::CameraIntrinsics& left,
                                              const hal::CameraIntrinsics& right) {
  control::FeatureVector s;
  const std::vector<std::array<double, 2>>* eyes[2] = {&*target.left, &*target.right};
  const hal::CameraIntrinsics* cameras[2] = {&left, &right};
  constexpr const char* kNames[2] = {"left", "right"};
  for (int eye = 0; eye < 2; ++eye) {
    for (int m = 0; m < control::kNumMarkers; ++m) {
      const auto& [u, v] = (*eyes[eye])[static_cast<std::size_t>(m)];
      const hal::CameraIntrinsics& k = *cameras[eye];
      if (!(u >= 0.0 && u < k.width && v >= 0.0 && v < k.height)) {
        throw std::runtime_error(fmt::format("{}: {} point {} ({}, {}) is outside the {}x{} image",
                                             file.string(), kNames[eye], m + 1, u, v, k.width,
                                             k.height));
      }
      s(control::FeatureIndex(m, eye == 0 ? control::kUL : control::kUR)) = u;
      s(control::FeatureIndex(m, eye == 0 ? control::kVL : control::kVR)) = v;
    }
  }
  return s;
}

control::JointVector PoseJoints(const std::filesystem::path& file, const PoseTargetFile& target,
                                const control::JointVector& box_min,
                                const control::JointVector& box_max) {
  control::JointVector q;
  for (int j = 0; j < control::kNumModelJoints; ++j) {
    q(j) = (*target.joints_deg)[static_cast<std::size_t>(j)] * kRadPerDeg;
    // A small tolerance: the box itself is given in degrees.
    if (!(q(j) >= box_min(j) - 1e-9 && q(j) <= box_max(j) + 1e-9)) {
      throw std::runtime_error(fmt::format(
          "{}: joints_deg[{}] = {} is outside the box the model was babbled in [{:.6g}, {:.6g}]",
          file.string(), j, (*target.joints_deg)[static_cast<std::size_t>(j)],
          box_min(j) / kRadPerDeg, box_max(j) / kRadPerDeg));
    }
  }
  return q;
}

}  // namespace cubreach::daemon

namespace cubreach::config {
void Schema<daemon::PoseTargetFile>::Describe(Fields<daemon::PoseTargetFile>* f) {
  using P = daemon::PoseTargetFile;
  const auto five =
      [](const std::vector<std::array<double, 2>>& points) -> std::optional<std::string> {
    if (points.size() != static_cast<std::size_t>(control::kNumMarkers)) {
      return fmt::format("needs {} points [u, v], one per marker (has {})", control::kNumMarkers,
                         points.size());
    }
    return std::nullopt;
  };
  f->Add("left", &P::left, "The markers' target points in the left eye [px]", five);
  f->Add("right", &P::right, "The markers' target points in the right eye [px]", five);
  f->Add("joints_deg", &P::joints_deg,
         "Or: a posture of the six modelled joints [deg], inside the babbling box");
  f->Add("show", &P::show,
         "joints_deg: go to the posture first and take the targets from what the eyes see "
         "there (default true); false: the model's prediction there, without going");
  f->Validate([](const P& p) -> std::optional<Problem> {
    const bool points = p.left || p.right;
    if (points && p.joints_deg) {
      return Problem{"joints_deg", "give either left and right, or joints_deg, not both"};
    }
    if (!points && !p.joints_deg) {
      return Problem{"left", "give left and right (five points each), or joints_deg"};
    }
    if (points && !p.left) return Problem{"left", "right is given: left is needed too"};
    if (points && !p.right) return Problem{"right", "left is given: right is needed too"};
    if (points && p.show) return Problem{"show", "only a posture (joints_deg) is shown"};
    return std::nullopt;
  });
}
}  // namespace cubreach::config
