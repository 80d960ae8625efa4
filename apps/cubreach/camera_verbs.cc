// `cubreach camera grab`: stereo pairs from a camera backend, to see that frames arrive.
//
//   cubreach camera grab --shm NAME [--count N] [--timeout S] [--save DIR]
//
// One line per pair (sequence, capture stamps, size); --save writes them as PNG. Exit 1 when
// the camera faults or no pair comes in time, saying why.

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "apps/cubreach/verbs.h"
#include "drivers/shm_camera/shm_stereo_camera.h"

namespace cubreach::cli {

namespace {

struct GrabOptions {
  std::string shm{"/cubreach-sim"};
  int count{5};
  double timeout_s{2.0};
  std::filesystem::path save;
};

void Grab(const GrabOptions& o) {
  shm_camera::ShmCameraOptions options;
  options.name = o.shm;
  options.open_timeout_s = o.timeout_s;
  // A writer is taken for dead only after the time this grab waits anyway.
  options.writer_timeout_s = std::max(options.writer_timeout_s, o.timeout_s);
  std::unique_ptr<shm_camera::ShmStereoCamera> camera;
  try {
    camera = std::make_unique<shm_camera::ShmStereoCamera>(options);
  } catch (const std::invalid_argument& e) {
    throw ExitError{2, e.what()};
  } catch (const std::exception& e) {
    throw ExitError{1, e.what()};
  }
  const hal::CameraIntrinsics k = camera->intrinsics(hal::Eye::kLeft);
  fmt::print("{}: {}x{}, fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}\n", o.shm, k.width, k.height, k.fx,
             k.fy, k.cx, k.cy);
  if (!o.save.empty()) std::filesystem::create_directories(o.save);
  hal::StereoFrame frame;
  for (int i = 0; i < o.count; ++i) {
    const hal::Status s = camera->Grab(&frame, static_cast<std::int64_t>(o.timeout_s * 1e9));
    if (s == hal::Status::kTimeout) {
      throw ExitError{1, fmt::format("no new pair from {} in {} s", o.shm, o.timeout_s)};
    }
    if (s != hal::Status::kOk) throw ExitError{1, camera->last_error()};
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
      "grab", "Grab stereo pairs from the simulator's shared-memory ring (the `shm` backend)");
  g->add_option("--shm", grab->shm, "The ring, as `cubreach sim --shm` names it")
      ->capture_default_str();
  g->add_option("--count", grab->count, "Pairs to grab")->check(CLI::Range(1, 1000000));
  g->add_option("--timeout", grab->timeout_s,
                "Wait at most this long for the ring and each pair [s]")
      ->check(CLI::Range(0.0, 600.0));
  g->add_option("--save", grab->save, "Write each pair here as PNG");
  g->callback([grab] { Grab(*grab); });
}

}  // namespace cubreach::cli
