#pragma once

/// @file
/// Each group of `cubreach` verbs lives in its own file and adds itself to the command line
/// through one of these functions (called from main.cc).

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "drivers/icub_can/bus_config.h"
#include "hal/stereo_camera.h"
#include "vision/chessboard_calibration.h"

namespace cubreach::app {
struct DaemonConfig;
}  // namespace cubreach::app

namespace cubreach::cli {

void AddConfigVerbs(CLI::App* app);
void AddDemoVerb(CLI::App* app);
void AddAnfisVerbs(CLI::App* app);      // anfis_verbs.cc: train, eval, export, import
void AddVisionVerbs(CLI::App* app);     // vision_verbs.cc: learn-color, detect, fit-ellipse
void AddSimVerbs(CLI::App* app);        // sim_verbs.cc: sim
void AddCtlVerb(CLI::App* app);         // ctl_verb.cc: ctl (client of cubreachd)
void AddCanVerbs(CLI::App* app);        // can_verbs.cc: can serve-boards, dump, discover, load
void AddReportVerb(CLI::App* app);      // report_verb.cc: report (remake a run's plots)
void AddCameraVerbs(CLI::App* app);     // camera_verbs.cc: camera grab, calibrate
void AddCalibrateVerbs(CLI::App* app);  // calibrate_verbs.cc: calibrate eye-head, hand-markers
void AddBringupVerbs(CLI::App* app);    // bringup_verbs.cc: bringup check
void AddRecordHeadVerb(CLI::App* calibrate);  // record_head_verb.cc: calibrate record-head

/// The buses of a config (can_verbs.cc): a daemon config whose robot uses the `can` (or
/// `replay`) backend, or a file holding the backend's options alone (`buses: [...]`).
/// config::ConfigError for a bad file or another backend.
std::vector<icub_can::BusConfig> LoadCanBuses(const std::string& file);

/// The cameras of a daemon config (`cameras:`), opened as cubreachd would (camera_verbs.cc).
/// ExitError 2 for a bad config or the robot backend's own cameras, 1 when they do not open.
std::unique_ptr<hal::StereoCamera> OpenConfiguredCameras(const std::filesystem::path& file,
                                                         std::string* name);
/// The same for a config already loaded from `file`.
std::unique_ptr<hal::StereoCamera> OpenConfiguredCameras(const app::DaemonConfig& config,
                                                         const std::filesystem::path& file,
                                                         std::string* name);

/// A chessboard from `--board COLUMNSxROWS` (inner corners) and `--square` [m]
/// (camera_verbs.cc); ExitError 2 for a bad pattern.
vision::Chessboard ParseChessboard(const std::string& pattern, double square_m);
/// Declares `--board` and `--square` on `verb` (camera_verbs.cc), for ParseChessboard.
void AddChessboardOptions(CLI::App* verb, std::string* pattern, double* square_m);

/// Thrown by a verb to end the program with `code` after printing `message` on stderr.
struct ExitError {
  int code;
  std::string message;
};

}  // namespace cubreach::cli
