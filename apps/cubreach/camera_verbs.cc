// `cubreach camera grab`: stereo pairs from a camera backend, to see that frames arrive.
//
//   cubreach camera grab (--shm NAME | --config FILE) [--count N] [--timeout S] [--save DIR]
//
// One line per pair (sequence, capture stamps, size); --save writes them as PNG. Exit 1 when
// the camera faults or no pair comes in time, saying why.

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/verbs.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "hal/backend_registry.h"

namespace cubreach::cli {

namespace {

struct GrabOptions {
  std::string shm{"/cubreach-sim"};
  std::filesystem::path config;  ///< a daemon config: its `cameras:` instead of --shm
  int count{5};
  double timeout_s{2.0};
  std::filesystem::path save;
};

// The cameras of a daemon config (`cameras:`), as cubreachd would open them.
std::unique_ptr<hal::StereoCamera> ConfiguredCameras(const std::filesystem::path& file,
                                                     std::string* name) {
  app::RegisterBackends();
  const app::DaemonConfig config = app::LoadDaemonConfig(file);  // ConfigError: exit 2
  if (config.cameras.backend == app::kRobotCameras) {
    throw ExitError{2, fmt::format("{}: cameras: '{}' are the robot backend's own; camera grab "
                                   "needs a camera backend (shm, opencv, files)",
                                   file.string(), app::kRobotCameras)};
  }
  *name = fmt::format("{} ({})", config.cameras.backend, file.string());
  try {
    return hal::Cameras().Create(config.cameras);
  } catch (const std::exception& e) {
    throw ExitError{1, e.what()};
  }
}

std::unique_ptr<hal::StereoCamera> ShmCameras(const GrabOptions& o) {
  shm_camera::ShmCameraOptions options;
  options.name = o.shm;
  options.open_timeout_s = o.timeout_s;
  // A writer is taken for dead only after the time this grab waits anyway.
  options.writer_timeout_s = std::max(options.writer_timeout_s, o.timeout_s);
  try {
    return std::make_unique<shm_camera::ShmStereoCamera>(options);
  } catch (const std::invalid_argument& e) {
    throw ExitError{2, e.what()};
  } catch (const std::exception& e) {
    throw ExitError{1, e.what()};
  }
}

void Grab(const GrabOptions& o) {
  std::string name = o.shm;
  const std::unique_ptr<hal::StereoCamera> camera =
      o.config.empty() ? ShmCameras(o) : ConfiguredCameras(o.config, &name);
  const hal::CameraIntrinsics k = camera->intrinsics(hal::Eye::kLeft);
  fmt::print("{}: {}x{}, fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}\n", name, k.width, k.height, k.fx,
             k.fy, k.cx, k.cy);
  if (!o.save.empty()) std::filesystem::create_directories(o.save);
  hal::StereoFrame frame;
  for (int i = 0; i < o.count; ++i) {
    const hal::Status s = camera->Grab(&frame, static_cast<std::int64_t>(o.timeout_s * 1e9));
    if (s == hal::Status::kTimeout) {
      throw ExitError{1, fmt::format("no new pair from {} in {} s", name, o.timeout_s)};
    }
    if (s != hal::Status::kOk) {
      const std::string why = camera->last_error();
      throw ExitError{1, why.empty() ? std::string(hal::ToString(s)) : why};
    }
    fmt::print("pair {}: left {:.6f} s, right {:.6f} s, {}x{}\n", frame.sequence,
               static_cast<double>(frame.left_capture_ns) * 1e-9,
               static_cast<double>(frame.right_capture_ns) * 1e-9, frame.left.cols,
               frame.left.rows);
    if (!o.save.empty()) {
      cv::imwrite((o.save / fmt::format("{:06}_left.png", frame.sequence)).string(), frame.left);
      cv::imwrite((o.save / fmt::format("{:06}_right.png", frame.sequence)).string(), frame.right);
    }
  }
}

}  // namespace

void AddCameraVerbs(CLI::App* app) {
  CLI::App* camera = app->add_subcommand("camera", "Stereo cameras");
  camera->require_subcommand(1);
  auto grab = std::make_shared<GrabOptions>();
  CLI::App* g = camera->add_subcommand(
      "grab",
      "Grab stereo pairs from the simulator's shared-memory ring (the `shm` backend), or from "
      "the cameras a daemon config names");
  g->add_option("--shm", grab->shm, "The ring, as `cubreach sim --shm` names it")
      ->capture_default_str();
  g->add_option("--config", grab->config,
                "A cubreachd config: grab from its `cameras:` (shm, opencv, files)")
      ->check(CLI::ExistingFile)
      ->excludes("--shm");
  g->add_option("--count", grab->count, "Pairs to grab")->check(CLI::Range(1, 1000000));
  g->add_option("--timeout", grab->timeout_s,
                "Wait at most this long for the ring and each pair [s]")
      ->check(CLI::Range(0.0, 600.0));
  g->add_option("--save", grab->save, "Write each pair here as PNG");
  g->callback([grab] { Grab(*grab); });
}

}  // namespace cubreach::cli
