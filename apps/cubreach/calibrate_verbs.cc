// `cubreach calibrate`: the robot's geometry measured from what its eyes saw (the cameras
// themselves: `cubreach camera calibrate`).
//
//   cubreach calibrate hand-markers --dataset FILE [--arm right|left] [--outlier-px 3]
//       [--arm-version 2.0] [--head-version 2.0]
//
// Each marker's position in the hand frame from a babbling dataset and the known kinematics
// (control/gaze/marker_calibration.h), printed beside the dataset's own value and as the
// `controller.hand_markers_m` block to paste into the daemon's config. Exit 1 when a marker
// was never seen by both eyes (the block then gives the dataset's value for it, marked).

#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "apps/cubreach/verbs.h"
#include "control/dataset.h"
#include "control/gaze/marker_calibration.h"
#include "kinematics/frames.h"
#include "kinematics/icub.h"

namespace cubreach::cli {

namespace {

struct HandMarkersOptions {
  std::filesystem::path dataset;
  std::string arm{"right"};
  double outlier_px{3.0};
  std::string arm_version{"2.0"};
  std::string head_version{"2.0"};
};

kinematics::HardwareVersion Version(const std::string& text, const char* option) {
  try {
    return kinematics::ParseHardwareVersion(text);
  } catch (const std::exception& e) {
    throw ExitError{2, fmt::format("{} '{}': {}", option, text, e.what())};
  }
}

void HandMarkers(const HandMarkersOptions& o) {
  control::BabblingDataset dataset;
  try {
    dataset = control::LoadBabblingDataset(o.dataset);
  } catch (const std::exception& e) {
    throw ExitError{2, e.what()};
  }
  kinematics::IcubKinematics::Versions versions;
  versions.arm = Version(o.arm_version, "--arm-version");
  versions.head = Version(o.head_version, "--head-version");
  const kinematics::IcubKinematics kin(versions, kinematics::RobotPlacement{});
  control::MarkerCalibrationOptions options;
  options.arm = o.arm == "left" ? kinematics::Side::kLeft : kinematics::Side::kRight;
  options.outlier_px = o.outlier_px;
  const std::vector<control::MarkerEstimate> estimates =
      control::EstimateHandMarkers(dataset, kin, options);
  fmt::print("{}: {} poses, {} observations; {} arm, kinematics arm {} head {}\n",
             o.dataset.string(), dataset.num_poses(), dataset.observations().size(), o.arm,
             o.arm_version, o.head_version);
  fmt::print("{:<14}{:>26}{:>26}{:>7}{:>8}{:>10}{:>8}{:>11}\n", "marker", "measured [mm]",
             "dataset's [mm]", "poses", "stereo", "outliers", "rms px", "spread mm");
  int missing = 0;
  for (std::size_t m = 0; m < estimates.size(); ++m) {
    const control::MarkerEstimate& e = estimates[m];
    const auto& d = dataset.header().markers[m].p_hand_m;
    const std::string given =
        fmt::format("[{:6.1f} {:6.1f} {:6.1f}]", 1e3 * d[0], 1e3 * d[1], 1e3 * d[2]);
    if (!e.valid) {
      ++missing;
      fmt::print("{:<14}{:>26}{:>26}{:>7}{:>8}   never seen by both eyes\n", e.name, "-", given,
                 e.poses, e.stereo_poses);
      continue;
    }
    fmt::print("{:<14}{:>26}{:>26}{:>7}{:>8}{:>10}{:>8.2f}{:>11.1f}\n", e.name,
               fmt::format("[{:6.1f} {:6.1f} {:6.1f}]", 1e3 * e.p_Hand.x(), 1e3 * e.p_Hand.y(),
                           1e3 * e.p_Hand.z()),
               given, e.poses, e.stereo_poses, e.outliers, e.rms_px, 1e3 * e.spread_m);
  }
  fmt::print(
      "\ncontroller:\n  hand_markers_m:  # measured by cubreach calibrate hand-markers "
      "from {}\n",
      o.dataset.filename().string());
  for (std::size_t m = 0; m < estimates.size(); ++m) {
    const control::MarkerEstimate& e = estimates[m];
    const auto& d = dataset.header().markers[m].p_hand_m;
    if (e.valid) {
      fmt::print("    - [{:.4f}, {:.4f}, {:.4f}]  # {}\n", e.p_Hand.x(), e.p_Hand.y(), e.p_Hand.z(),
                 e.name);
    } else {
      fmt::print("    - [{:.4f}, {:.4f}, {:.4f}]  # {}: NOT MEASURED, the dataset's value\n", d[0],
                 d[1], d[2], e.name);
    }
  }
  if (missing > 0) {
    throw ExitError{
        1, fmt::format("{} marker{} never seen by both eyes: babble where the eyes "
                       "see {} (gaze_follows_hand, a wider box)",
                       missing, missing == 1 ? " was" : "s were", missing == 1 ? "it" : "them")};
  }
}

}  // namespace

void AddCalibrateVerbs(CLI::App* app) {
  CLI::App* calibrate = app->add_subcommand(
      "calibrate",
      "Measure the robot's geometry from what its eyes saw (the cameras: camera calibrate)");
  calibrate->require_subcommand(1);
  auto markers = std::make_shared<HandMarkersOptions>();
  CLI::App* h = calibrate->add_subcommand(
      "hand-markers",
      "Each hand marker's position in the hand frame, from a babbling dataset and the known "
      "kinematics (controller.hand_markers_m)");
  h->add_option("--dataset", markers->dataset,
                "A babbling dataset (cubreach demo's babble.dat, "
                "cubreachd's activities dataset)")
      ->required()
      ->check(CLI::ExistingFile);
  h->add_option("--arm", markers->arm, "The arm that babbled")
      ->check(CLI::IsMember({"right", "left"}))
      ->capture_default_str();
  h->add_option("--outlier-px", markers->outlier_px,
                "Leave out observations further than this from the fit [px]")
      ->check(CLI::Range(0.1, 1000.0))
      ->capture_default_str();
  h->add_option("--arm-version", markers->arm_version, "iKin arm and torso version")
      ->capture_default_str();
  h->add_option("--head-version", markers->head_version, "iKin eye version")->capture_default_str();
  h->callback([markers] { HandMarkers(*markers); });
}

}  // namespace cubreach::cli
