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
//
//   cubreach calibrate eye-head --dir DIR [--board 9x6] [--square 0.025] [--calibration FILE]
//   (the folder recorded on the robot by `cubreach calibrate record-head`, record_head_verb.cc)
//
// The camera in each eye (hand-eye) and the eyes' encoder zeros from a chessboard held still
// and seen from several head postures (control/gaze/eye_head_calibration.h). DIR holds the
// pairs (NNNNNN_left.png, NNNNNN_right.png, in DIR or DIR/frames) and one JSON line per pair
// with the encoders (`{"sequence": N, "joints": {"head": [6 rad], "torso": [3 rad]}}`, in
// joints.jsonl or a `cubreach sim --record` folder's truth.jsonl). Only pairs taken with the
// head at rest (the same encoders as the pair before) are used, the last of each rest.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/cubreach/verbs.h"
#include "control/dataset.h"
#include "control/gaze/eye_head_calibration.h"
#include "control/gaze/marker_calibration.h"
#include "drivers/cv_camera/calibration.h"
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

kinematics::IcubKinematics Kinematics(const std::string& arm, const std::string& head) {
  kinematics::IcubKinematics::Versions versions;
  versions.arm = Version(arm, "--arm-version");
  versions.head = Version(head, "--head-version");
  return kinematics::IcubKinematics(versions, kinematics::RobotPlacement{});
}

/// Declares `--arm-version` and `--head-version` on `verb`, for Kinematics().
void AddKinematicsVersionOptions(CLI::App* verb, std::string* arm, std::string* head) {
  verb->add_option("--arm-version", *arm, "iKin arm and torso version")->capture_default_str();
  verb->add_option("--head-version", *head, "iKin eye version")->capture_default_str();
}

void HandMarkers(const HandMarkersOptions& o) {
  control::BabblingDataset dataset;
  try {
    dataset = control::LoadBabblingDataset(o.dataset);
  } catch (const std::exception& e) {
    throw ExitError{2, e.what()};
  }
  const kinematics::IcubKinematics kin = Kinematics(o.arm_version, o.head_version);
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

struct EyeHeadOptions {
  std::filesystem::path dir;
  std::string board{"9x6"};
  double square_m{0.025};
  std::filesystem::path calibration;  ///< the eyes' intrinsics (empty: the iCub's nominal ones)
  std::string arm_version{"2.0"};
  std::string head_version{"2.0"};
};

double Deg(double rad) {
  return rad * 180.0 / std::numbers::pi;
}

// The pairs of a folder taken with the head at rest: the last pair of each run of pairs whose
// head encoders equal the previous pair's.
std::vector<control::EyeHeadView> RestingViews(const EyeHeadOptions& o,
                                               const vision::Chessboard& board, int* pairs,
                                               cv::Size* size) {
  std::filesystem::path joints = o.dir / "joints.jsonl";
  if (!std::filesystem::exists(joints)) joints = o.dir / "truth.jsonl";
  std::ifstream in(joints);
  if (!in) {
    throw ExitError{2, fmt::format("{}: no joints.jsonl or truth.jsonl (the encoders at each pair)",
                                   o.dir.string())};
  }
  const std::filesystem::path frames =
      std::filesystem::is_directory(o.dir / "frames") ? o.dir / "frames" : o.dir;
  struct Pair {
    std::int64_t sequence;
    control::EyeHeadView view;
  };
  std::vector<Pair> resting;
  std::optional<control::EyeHeadView> previous;
  std::int64_t previous_sequence = -1;
  bool previous_rests = false;
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    if (line.empty()) continue;
    control::EyeHeadView view;
    std::int64_t sequence = 0;
    try {
      const nlohmann::json j = nlohmann::json::parse(line);
      sequence = j.at("sequence").get<std::int64_t>();
      const auto head = j.at("joints").at("head").get<std::vector<double>>();
      const auto torso = j.at("joints").at("torso").get<std::vector<double>>();
      if (head.size() != view.head.size() || torso.size() != view.torso.size()) {
        throw std::invalid_argument("expected 6 head and 3 torso angles");
      }
      std::copy(head.begin(), head.end(), view.head.begin());
      std::copy(torso.begin(), torso.end(), view.torso.begin());
    } catch (const std::exception& e) {
      throw ExitError{2, fmt::format("{}:{}: {}", joints.string(), line_number, e.what())};
    }
    ++*pairs;
    bool rests = false;
    if (previous) {
      rests = true;
      for (std::size_t i = 0; i < view.head.size(); ++i) {
        rests = rests && std::abs(view.head[i] - previous->head[i]) < 1e-5;
      }
    }
    // A rest ended at the previous pair: keep it.
    if (previous_rests && !rests) resting.push_back({previous_sequence, *previous});
    previous = view;
    previous_sequence = sequence;
    previous_rests = rests;
  }
  if (previous_rests) resting.push_back({previous_sequence, *previous});
  std::vector<control::EyeHeadView> views;
  for (Pair& p : resting) {
    const std::array<std::filesystem::path, 2> files{
        frames / fmt::format("{:06}_left.png", p.sequence),
        frames / fmt::format("{:06}_right.png", p.sequence)};
    for (std::size_t e = 0; e < 2; ++e) {
      const cv::Mat image = cv::imread(files[e].string());
      if (image.empty()) throw ExitError{1, fmt::format("{}: cannot read it", files[e].string())};
      *size = image.size();
      p.view.corners[e] = vision::FindChessboard(image, board);
    }
    views.push_back(p.view);
  }
  return views;
}

void EyeHead(const EyeHeadOptions& o) {
  const vision::Chessboard board = ParseChessboard(o.board, o.square_m);
  int pairs = 0;
  cv::Size size;
  const std::vector<control::EyeHeadView> views = RestingViews(o, board, &pairs, &size);
  int seen = 0;
  for (const control::EyeHeadView& v : views)
    seen += !v.corners[0].empty() && !v.corners[1].empty();
  fmt::print("{}: {} pairs, {} with the head at rest, {} of them with the board in both eyes\n",
             o.dir.string(), pairs, views.size(), seen);
  std::array<hal::CameraIntrinsics, 2> eyes;
  try {
    eyes = {cv_camera::EyeIntrinsics(o.calibration, hal::Eye::kLeft, size),
            cv_camera::EyeIntrinsics(o.calibration, hal::Eye::kRight, size)};
  } catch (const std::exception& e) {
    throw ExitError{2, e.what()};
  }
  const kinematics::IcubKinematics kin = Kinematics(o.arm_version, o.head_version);
  control::EyeHeadCalibration r;
  try {
    r = control::CalibrateEyeHead(views, board, eyes, kin);
  } catch (const std::invalid_argument& e) {
    throw ExitError{1, e.what()};
  }
  fmt::print(
      "camera in the eye, from the kinematics' mounting (hand-eye, Park; then the "
      "bundle, {:.3f} px):\n",
      r.rms_mounting_px);
  for (std::size_t e = 0; e < 2; ++e) {
    const Eigen::Isometry3d d = r.X_LinkCamera_kinematics[e].inverse() * r.X_LinkCamera_hand_eye[e];
    fmt::print(
        "  {} eye: hand-eye turned {:.2f} deg, moved {:.1f} mm; refined: turned {:.3f} deg, "
        "moved {:.2f} mm\n",
        e == 0 ? "left" : "right", Deg(Eigen::AngleAxisd(d.linear()).angle()),
        1e3 * d.translation().norm(), r.camera_rotation_error_deg[e], 1e3 * r.camera_offset_m[e]);
  }
  const std::array<const char*, 3> names{"eyes_tilt", "eyes_version", "eyes_vergence"};
  fmt::print(
      "eye encoder offsets (add to the readings): tilt {:+.2f} deg, version {:+.2f} deg, "
      "vergence {:+.2f} deg\n",
      Deg(r.eye_zero_offsets_rad[0]), Deg(r.eye_zero_offsets_rad[1]),
      Deg(r.eye_zero_offsets_rad[2]));
  fmt::print(
      "corner reprojection over {} postures: {:.3f} px as read, {:.3f} px with the offsets\n",
      r.views, r.rms_as_read_px, r.rms_with_offsets_px);
  fmt::print(
      "new zero_deg of the head group's joints (robot.options.buses[].groups.head), the "
      "old one plus:\n");
  for (std::size_t i = 0; i < 3; ++i) {
    fmt::print("  {:<14} {:+.3f}\n", names[i], -Deg(r.eye_zero_offsets_rad[i]));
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
  AddKinematicsVersionOptions(h, &markers->arm_version, &markers->head_version);
  h->callback([markers] { HandMarkers(*markers); });

  auto eye_head = std::make_shared<EyeHeadOptions>();
  CLI::App* e = calibrate->add_subcommand(
      "eye-head",
      "The camera in each eye (hand-eye) and the eyes' encoder zeros, from a chessboard held "
      "still and seen from several head postures");
  e->add_option("--dir", eye_head->dir,
                "Pairs and the encoders at each (joints.jsonl, or a `cubreach sim --record` "
                "folder)")
      ->required()
      ->check(CLI::ExistingDirectory);
  AddChessboardOptions(e, &eye_head->board, &eye_head->square_m);
  e->add_option("--calibration", eye_head->calibration,
                "The eyes' intrinsics (camera calibrate's file); default: the iCub's nominal ones")
      ->check(CLI::ExistingFile);
  AddKinematicsVersionOptions(e, &eye_head->arm_version, &eye_head->head_version);
  e->callback([eye_head] { EyeHead(*eye_head); });
  AddRecordHeadVerb(calibrate);
}

}  // namespace cubreach::cli
