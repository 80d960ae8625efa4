// `cubreach camera grab`: stereo pairs from a camera backend, to see that frames arrive.
//
//   cubreach camera grab (--shm NAME | --config FILE) [--count N] [--timeout S] [--save DIR]
//
// One line per pair (sequence, capture stamps, size); --save writes them as PNG. Exit 1 when
// the camera faults or no pair comes in time, saying why.
//
// `cubreach camera calibrate`: the stereo pair's intrinsics and extrinsics from a chessboard.
//
//   cubreach camera calibrate (--dir DIR | --shm NAME | --config FILE) --out FILE
//       [--board 9x6] [--square 0.025] [--views N] [--max-rms PX]
//
// From a folder of pairs, every pair; from live cameras, until N views are kept. Each kept
// view prints which image cells still lack corners; the end prints the RMS reprojection
// errors and writes the stereo calibration file the opencv and files backends read. Exit 1
// when there are too few views or the error exceeds --max-rms.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numbers>
#include <string>
#include <tuple>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/imgcodecs.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/verbs.h"
#include "drivers/cv_camera/calibration_file.h"
#include "drivers/cv_camera/files_stereo_camera.h"
#include "drivers/shm_camera/shm_stereo_camera.h"
#include "hal/backend_registry.h"
#include "vision/chessboard_calibration.h"

namespace cubreach::cli {

namespace {

struct GrabOptions {
  std::string shm{"/cubreach-sim"};
  std::filesystem::path config;  ///< a daemon config: its `cameras:` instead of --shm
  int count{5};
  double timeout_s{2.0};
  std::filesystem::path save;
};

std::unique_ptr<hal::StereoCamera> ShmCameras(const std::string& name, double timeout_s) {
  shm_camera::ShmCameraOptions options;
  options.name = name;
  options.open_timeout_s = timeout_s;
  // A writer is taken for dead only after the time this grab waits anyway.
  options.writer_timeout_s = std::max(options.writer_timeout_s, timeout_s);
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
      o.config.empty() ? ShmCameras(o.shm, o.timeout_s) : OpenConfiguredCameras(o.config, &name);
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

struct CalibrateOptions {
  std::filesystem::path dir;  ///< a folder of pairs instead of live cameras
  std::string shm;
  std::filesystem::path config;
  std::filesystem::path out;
  std::string board{"9x6"};
  double square_m{0.025};
  int views{20};  ///< live cameras: stop after this many kept views
  double timeout_s{30.0};
  double min_motion_px{8.0};
  double max_rms_px{1.0};
};

void PrintCoverage(const vision::StereoCalibrator& calibrator) {
  for (const hal::Eye eye : {hal::Eye::kLeft, hal::Eye::kRight}) {
    const vision::ImageCoverage& c = calibrator.coverage(eye);
    const std::vector<std::string> missing = c.Missing();
    fmt::print("  {} eye: {}/{} cells [{}]{}{}\n", eye == hal::Eye::kLeft ? "left" : "right",
               c.covered(), vision::ImageCoverage::cells(), c.Map(),
               missing.empty() ? "" : "; still without corners: ", fmt::join(missing, ", "));
  }
}

void Calibrate(const CalibrateOptions& o) {
  const vision::Chessboard board = ParseChessboard(o.board, o.square_m);
  std::string name;
  std::unique_ptr<hal::StereoCamera> camera;
  const bool folder = !o.dir.empty();
  if (folder) {
    cv_camera::FilesCameraOptions files;
    files.dir = o.dir;
    files.rate_hz = 1e6;  // as fast as they are read
    name = o.dir.string();
    try {
      camera = std::make_unique<cv_camera::FilesStereoCamera>(files);
    } catch (const std::exception& e) {
      throw ExitError{1, e.what()};
    }
  } else if (!o.config.empty()) {
    camera = OpenConfiguredCameras(o.config, &name);
  } else {
    name = o.shm;
    camera = ShmCameras(o.shm, o.timeout_s);
  }
  const hal::CameraIntrinsics k = camera->intrinsics(hal::Eye::kLeft);
  vision::StereoCalibrator calibrator(board, cv::Size(k.width, k.height), o.min_motion_px);
  fmt::print("{}: {}x{}; board {}x{} inner corners, squares {} m\n", name, k.width, k.height,
             board.inner_columns, board.inner_rows, board.square_m);
  const auto* files = dynamic_cast<const cv_camera::FilesStereoCamera*>(camera.get());
  hal::StereoFrame frame;
  int pairs = 0, in_neither = 0, in_one = 0;
  while (folder || calibrator.views() < o.views) {
    const std::uint64_t bad_before = files != nullptr ? files->bad_pairs() : 0;
    const hal::Status s = camera->Grab(&frame, static_cast<std::int64_t>(o.timeout_s * 1e9));
    if (s == hal::Status::kTimeout) {
      throw ExitError{1, fmt::format("no new pair from {} in {} s", name, o.timeout_s)};
    }
    if (s != hal::Status::kOk) {
      if (files != nullptr && files->bad_pairs() > bad_before) {
        fmt::print("skipped: {}\n", camera->last_error());
        continue;
      }
      if (folder) break;  // the folder's last pair was read
      const std::string why = camera->last_error();
      throw ExitError{1, why.empty() ? std::string(hal::ToString(s)) : why};
    }
    ++pairs;
    const vision::StereoCalibrator::Verdict v = calibrator.Add(frame.left, frame.right);
    using V = vision::StereoCalibrator::Verdict;
    if (v == V::kWrongSize) {
      throw ExitError{1, fmt::format("pair {}: {}", frame.sequence, vision::ToString(v))};
    }
    in_neither += v == V::kNotInEither ? 1 : 0;
    in_one += v == V::kNotInLeft || v == V::kNotInRight ? 1 : 0;
    if (v != V::kKept) continue;
    fmt::print("view {} (pair {}):\n", calibrator.views(), frame.sequence);
    PrintCoverage(calibrator);
  }
  fmt::print("{} pairs: {} views kept, {} with the board in one eye only, {} in neither\n", pairs,
             calibrator.views(), in_one, in_neither);
  vision::StereoCalibrationResult r;
  try {
    r = calibrator.Calibrate();
  } catch (const std::runtime_error& e) {
    throw ExitError{1, e.what()};
  }
  for (const auto& [eye, ki, rms] :
       {std::tuple{"left", r.left, r.left_rms_px}, std::tuple{"right", r.right, r.right_rms_px}}) {
    fmt::print(
        "{} eye: fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}, distortion [{:.4f}], RMS {:.3f} px\n",
        eye, ki.fx, ki.fy, ki.cx, ki.cy, fmt::join(ki.distortion, ", "), rms);
  }
  const Eigen::AngleAxisd rotation(r.X_RightLeft.linear());
  fmt::print("pair: baseline {:.2f} mm, rotation {:.2f} deg, RMS {:.3f} px over {} views\n",
             1e3 * r.X_RightLeft.translation().norm(), rotation.angle() * 180.0 / std::numbers::pi,
             r.rms_px, r.views);
  cv_camera::SaveStereoCalibration(o.out, r.left, r.right, r.X_RightLeft, {r.rms_px, r.views});
  fmt::print(
      "wrote {} (left_calibration and right_calibration of the opencv and files "
      "backends)\n",
      o.out.string());
  if (r.rms_px > o.max_rms_px) {
    throw ExitError{1, fmt::format("the pair's RMS reprojection error {:.3f} px exceeds "
                                   "--max-rms {} px: check the board's size and flatness, and "
                                   "the views",
                                   r.rms_px, o.max_rms_px)};
  }
}

}  // namespace

std::unique_ptr<hal::StereoCamera> OpenConfiguredCameras(const std::filesystem::path& file,
                                                         std::string* name) {
  app::RegisterBackends();
  return OpenConfiguredCameras(app::LoadDaemonConfig(file), file, name);  // ConfigError: exit 2
}

std::unique_ptr<hal::StereoCamera> OpenConfiguredCameras(const app::DaemonConfig& config,
                                                         const std::filesystem::path& file,
                                                         std::string* name) {
  if (config.cameras.backend == app::kRobotCameras) {
    throw ExitError{2, fmt::format("{}: cameras: '{}' are the robot backend's own; this verb "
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

vision::Chessboard ParseChessboard(const std::string& pattern, double square_m) {
  vision::Chessboard board;
  board.square_m = square_m;
  char x = 0;
  char rest = 0;
  if (std::sscanf(pattern.c_str(), "%d%c%d%c", &board.inner_columns, &x, &board.inner_rows,
                  &rest) != 3 ||
      (x != 'x' && x != 'X') || board.inner_columns < 2 || board.inner_rows < 2) {
    throw ExitError{2, fmt::format("--board '{}': expected COLUMNSxROWS of inner corners, e.g. "
                                   "9x6, each at least 2",
                                   pattern)};
  }
  return board;
}

void AddChessboardOptions(CLI::App* verb, std::string* pattern, double* square_m) {
  verb->add_option("--board", *pattern, "Inner corners COLUMNSxROWS")->capture_default_str();
  verb->add_option("--square", *square_m, "Side of a square [m]")
      ->check(CLI::Range(1e-4, 1.0))
      ->capture_default_str();
}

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

  auto cal = std::make_shared<CalibrateOptions>();
  CLI::App* c = camera->add_subcommand(
      "calibrate",
      "Calibrate the stereo pair from a chessboard: from a folder of pairs or from live "
      "cameras, with the image regions still lacking corners after each view");
  auto* dir = c->add_option("--dir", cal->dir,
                            "A folder of NAME_left.png/NAME_right.png pairs (or a `cubreach sim "
                            "--record` folder): every pair is tried")
                  ->check(CLI::ExistingDirectory);
  auto* shm = c->add_option("--shm", cal->shm, "Live: the simulator's shared-memory ring");
  auto* config = c->add_option("--config", cal->config,
                               "Live: the cameras of a cubreachd config (opencv, shm, files)")
                     ->check(CLI::ExistingFile);
  dir->excludes(shm)->excludes(config);
  shm->excludes(config);
  c->add_option("--out", cal->out, "The calibration file to write (OpenCV YAML)")->required();
  AddChessboardOptions(c, &cal->board, &cal->square_m);
  c->add_option("--views", cal->views, "Live: stop after this many kept views")
      ->check(CLI::Range(vision::StereoCalibrator::kMinViews, 1000))
      ->capture_default_str();
  c->add_option("--timeout", cal->timeout_s, "Live: wait at most this long for a pair [s]")
      ->check(CLI::Range(0.0, 600.0));
  c->add_option("--min-motion", cal->min_motion_px,
                "Keep a view only when the board moved this much since the last [px]")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  c->add_option("--max-rms", cal->max_rms_px, "Fail above this reprojection error [px]")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  c->callback([cal] {
    if (cal->dir.empty() && cal->shm.empty() && cal->config.empty()) {
      throw ExitError{2, "camera calibrate: give --dir, --shm or --config"};
    }
    Calibrate(*cal);
  });
}

}  // namespace cubreach::cli
