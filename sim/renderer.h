#pragma once

/// @file
/// Renders the scene headless with OpenGL 3.3 (core profile) through EGL — Mesa's llvmpipe
/// software rasteriser when there is no GPU — into off-screen framebuffers: the two eye cameras
/// from their poses and intrinsics, and a world-view camera for reports. Shading is ambient
/// plus Lambertian diffuse from the scenario's directional lights, with optional multisample
/// anti-aliasing. The renderer reads only SceneDescription and ScenePose values, never the
/// physics, so it may run on its own thread.
///
/// Pixel convention: the projection puts OpenCV's pixel centre (u, v) = (i, j) at the centre
/// of pixel (i, j), so a point projected with kinematics::Project lands where it is drawn.

#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

#include "hal/stereo_camera.h"
#include "sim/scene.h"

namespace cubreach::sim {

/// A pinhole camera: pose (OpenCV frame: z forward, x right, y down) and intrinsics.
struct CameraView {
  Eigen::Isometry3d X_WorldCamera{Eigen::Isometry3d::Identity()};
  hal::CameraIntrinsics intrinsics{};
  double near_m{0.02};
  double far_m{20.0};
};

/// A camera at `position` looking at `look_at` with world z up in the image.
CameraView LookAtView(const Eigen::Vector3d& position, const Eigen::Vector3d& look_at, int width,
                      int height, double vertical_fov_deg);
/// The world-view camera of a scene.
CameraView WorldView(const SceneDescription& scene);
/// An eye camera of a scene at `pose` (0 left, 1 right).
CameraView EyeView(const SceneDescription& scene, const ScenePose& pose, int eye);

/// Not copyable. Each call makes the renderer's GL context current on the calling thread and
/// releases it before returning, so one renderer may serve different threads, one at a time.
class Renderer {
 public:
  /// Opens an EGL display (Mesa's surfaceless platform, else the EGL device platform, else the
  /// default display; CUBREACH_EGL_PLATFORM=surfaceless|device|default forces one), creates a
  /// context and uploads the meshes. Throws std::runtime_error saying what failed.
  explicit Renderer(const SceneDescription& scene);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders the scene at `pose` seen from `view` into `image` (8-bit BGR; reallocated only when
  /// the size changes).
  void Render(const ScenePose& pose, const CameraView& view, cv::Mat* image);
  /// Renders both eyes (one context switch for the pair).
  void RenderStereo(const ScenePose& pose, cv::Mat* left, cv::Mat* right);

  /// "llvmpipe (LLVM …)" or the GPU's name, and which EGL platform was used.
  const std::string& description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cubreach::sim
