#pragma once

/// @file
/// Babbling data: what one capture holds (fixed size, for the real-time ring), the dataset in
/// memory, its file (atomic creation, durable appends, resume after an interruption), and a
/// coverage summary of joint space and image space.
///
/// File format "cubreach-babbling-dataset", version 1 or 2: a text file whose leading lines start
/// with "# " and hold a YAML header, followed by one line per observation (one marker at one
/// pose):
///
/// @code
///   # format: cubreach-babbling-dataset
///   # version: 1
///   # robot: default
///   # joint_names: [r_shoulder_pitch, r_shoulder_roll, r_shoulder_yaw, r_elbow, r_wrist_prosup, r_wrist_pitch]
///   # held_joint: {name: r_wrist_yaw, position_rad: 0.0873}
///   # head_rad: [-0.5585, 0, -0.2793, -0.4363, 0, 0.1920]
///   # torso_rad: [0, 0, 0]
///   # cameras:
///   #   - {width: 320, height: 240, fx: 257.34, fy: 257.34, cx: 160, cy: 120}
///   #   - {width: 320, height: 240, fx: 257.34, fy: 257.34, cx: 160, cy: 120}
///   # markers:
///   #   - {name: palm, p_hand_m: [0, 0, -0.003]}
///   #   ...
///   # columns: pose marker eyes q0 q1 q2 q3 q4 q5 px py pz u_left v_left u_right v_right
///   # end-header
///   0 0 3 -0.52 0.61 0.33 1.2 -0.1 -0.4 0 0 -0.003 151.23 98.40 131.77 97.95
/// @endcode
///
/// `pose` is the index of the pose in the babbling sequence (a resumed session continues after
/// the largest one in the file), `marker` the 0-based index into the header's markers, `eyes`
/// which eyes saw it (1 left, 2 right, 3 both; the coordinates of an eye that did not see it
/// are written as 0), q in radians, p in metres in the hand frame, (u, v) in pixels.
/// Version 1 is babbled with the head held at `head_rad`. Version 2 is babbled with the head
/// moving: each row ends with the head encoders at its pose (columns head0 … head5 [rad]), and
/// `head_rad` is the reference view the forward model learns in (control/gaze/view_transfer.h).
/// Observations are appended whole lines at a time and flushed to disk, so an interruption
/// loses at most the record being written; a last line without its newline is such a torn
/// record, and the loader drops it with a warning instead of failing.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/feature_model.h"
#include "core/config_schema.h"
#include "core/numeric_table.h"
#include "hal/stereo_camera.h"

namespace cubreach::control {

/// Markers a dataset or a capture holds at most (the model uses kNumMarkers of them).
inline constexpr int kMaxMarkers = 8;

// ---------------------------------------------------------------------------------------------
// Captures (real-time side).

/// One marker in one capture, per eye (0 left, 1 right). Plain data.
struct MarkerCapture {
  std::array<bool, 2> seen{false, false};
  std::array<double, 2> u_px{0.0, 0.0};
  std::array<double, 2> v_px{0.0, 0.0};
};

/// Everything one babbling pose gave: the measured joint angles and each marker's image
/// position in both eyes. Trivially copyable and of fixed size, so that the real-time loop can
/// hand it to a writer thread through an rt::SpscRing.
struct Capture {
  std::int64_t pose{0};          ///< index in the babbling sequence
  std::int64_t capture_ns{0};    ///< capture time of the frame the image positions come from
  std::array<double, kNumModelJoints> q{};  ///< the six model joints, measured [rad]
  std::array<double, 6> head{};  ///< head encoders at the capture [rad]
  std::int32_t num_markers{0};
  std::array<MarkerCapture, kMaxMarkers> markers{};
  /// Markers seen in at least one eye.
  int num_seen() const {
    int n = 0;
    for (int m = 0; m < num_markers; ++m) {
      if (markers[static_cast<std::size_t>(m)].seen[0] || markers[static_cast<std::size_t>(m)].seen[1]) ++n;
    }
    return n;
  }
};

// ---------------------------------------------------------------------------------------------
// Header.

/// The joint held fixed while babbling (the wrist yaw).
struct HeldJoint {
  std::string name{"r_wrist_yaw"};
  double position_rad{0.0};
};

/// A camera's image size and pinhole intrinsics [px]: hal::CameraIntrinsics without its
/// distortion, with its defaults.
struct DatasetCamera {
  static constexpr hal::CameraIntrinsics kDefault{};
  int width{kDefault.width};
  int height{kDefault.height};
  double fx{kDefault.fx};
  double fy{kDefault.fy};
  double cx{kDefault.cx};
  double cy{kDefault.cy};
  friend bool operator==(const DatasetCamera&, const DatasetCamera&) = default;
  hal::CameraIntrinsics ToIntrinsics() const;
  static DatasetCamera FromIntrinsics(const hal::CameraIntrinsics& k);
};

/// A hand marker: its name and where it is in the hand frame.
struct DatasetMarker {
  std::string name;
  std::array<double, 3> p_hand_m{};
  friend bool operator==(const DatasetMarker&, const DatasetMarker&) = default;
};

/// What holds for every observation of a dataset (and of a model trained on it).
struct DatasetHeader {
  std::string format{"cubreach-babbling-dataset"};
  /// 1: the head held at head_rad; 2: the head moved, rows carry it (SetHeadMoves).
  int version{1};
  std::string robot{"unnamed"};          ///< free text: the scenario or robot babbled with
  std::vector<std::string> joint_names;  ///< the six model joints, q0 … q5
  HeldJoint held_joint{};
  /// Head board angles: held while babbling (version 1), the reference view (version 2).
  std::array<double, 6> head_rad{};
  std::array<double, 3> torso_rad{};  ///< torso board angles, held while babbling
  std::vector<DatasetCamera> cameras{DatasetCamera{}, DatasetCamera{}};  ///< left, right
  std::vector<DatasetMarker> markers;
  std::string columns{
      "pose marker eyes q0 q1 q2 q3 q4 q5 px py pz u_left v_left u_right v_right"};

  /// True for version 2: the head moved while babbling.
  bool head_moves() const { return version >= 2; }
  /// Makes this a version-2 header (rows carry the head) or a version-1 one.
  void SetHeadMoves(bool moves);

  /// What differs between two headers (for a resume that does not match), or nothing. Angles
  /// and positions compare within `tolerance`.
  std::optional<std::string> Difference(const DatasetHeader& other,
                                        double tolerance = 1e-9) const;
  /// Checks sizes and values (6 joint names, 2 cameras, 1 … kMaxMarkers markers, finite
  /// numbers); throws std::invalid_argument saying what is wrong.
  void Validate() const;
};

// ---------------------------------------------------------------------------------------------
// Dataset in memory.

/// One marker at one pose: the sample the forward model learns from.
struct Observation {
  std::int64_t pose{0};
  int marker{0};
  std::array<bool, 2> seen{false, false};  ///< left, right
  JointVector q{JointVector::Zero()};
  std::array<double, 3> p_hand_m{};
  std::array<double, 4> s{};  ///< u_left, v_left, u_right, v_right [px] (0 where not seen)
  /// The head encoders at the pose [rad]: the header's head_rad in a version-1 dataset.
  std::array<double, 6> head{};
  int line{0};                ///< line in the file it came from (0 when not loaded)
};

/// A dataset file that cannot be read: `what()` reads "FILE:LINE:COLUMN: MESSAGE" (a table
/// error: the file is a table with a header).
class DatasetError : public files::TableError {
 public:
  using files::TableError::TableError;
};

/// A header and its observations. Copyable and movable.
class BabblingDataset {
 public:
  BabblingDataset() = default;
  /// An empty dataset (validates the header: std::invalid_argument).
  explicit BabblingDataset(DatasetHeader header, std::string source = "<memory>");

  const DatasetHeader& header() const { return header_; }
  const std::vector<Observation>& observations() const { return observations_; }
  /// Where it came from (the file), for messages and provenance.
  const std::string& source() const { return source_; }
  /// Remarks from loading (e.g. a torn last record that was dropped).
  const std::vector<std::string>& warnings() const { return warnings_; }
  /// Lines of the text that hold the loaded records completely (header included): 0 when the
  /// whole text was used; otherwise a torn last record, and the pose it belonged to, follow.
  int complete_lines() const { return complete_lines_; }
  int num_markers() const { return static_cast<int>(header_.markers.size()); }

  /// Adds the markers seen in `capture` (one observation per marker seen in at least one eye),
  /// with the marker positions of the header. Throws std::invalid_argument for a capture with
  /// the wrong number of markers or a non-finite value.
  void Add(const Capture& capture);
  void Add(Observation observation);

  /// Distinct poses with at least one observation.
  int num_poses() const;
  /// One past the largest pose index (0 when empty): where a resumed session continues.
  std::int64_t next_pose() const;

  /// FNV-1a hash of the header's numbers and every observation, as 16 hex digits (identifies
  /// the data in a model's training report).
  std::string Hash() const;

  /// The observations as file lines (no header), and the whole file text.
  static std::string FormatObservations(std::span<const Observation> observations,
                                        bool with_head = false);
  std::string ToText() const;

 private:
  friend BabblingDataset LoadBabblingDataset(const std::filesystem::path& path);
  friend BabblingDataset ParseBabblingDataset(std::string_view text, const std::string& source);
  DatasetHeader header_;
  std::vector<Observation> observations_;
  std::string source_{"<memory>"};
  std::vector<std::string> warnings_;
  int complete_lines_{0};
};

/// Reads a dataset file. Throws DatasetError (FILE:LINE:COLUMN) for a missing or malformed
/// header, a bad row (junk, NaN, wrong column count, unknown marker, bad eyes code, a marker
/// position that disagrees with the header) and config::ConfigError-style messages for header
/// keys; a torn last line is dropped with a warning.
BabblingDataset LoadBabblingDataset(const std::filesystem::path& path);
/// The same from text; `source` names it in messages.
BabblingDataset ParseBabblingDataset(std::string_view text, const std::string& source);
/// Writes `dataset` atomically (a reader sees the old file or the new one).
void SaveBabblingDataset(const std::filesystem::path& path, const BabblingDataset& dataset);

/// Appends captures to a dataset file as they arrive: used by the non-real-time thread that
/// drains the babbler's ring. Not copyable; movable.
class DatasetWriter {
 public:
  /// Opens `path` for appending. A missing file is created with `header` (atomically). An
  /// existing one is loaded and resumed: its header must match `header` (std::runtime_error
  /// naming the difference otherwise), and a torn last record is removed (the file is rewritten
  /// atomically without it). The data already there are available through dataset().
  DatasetWriter(const std::filesystem::path& path, const DatasetHeader& header);

  /// Appends the observations of `captures` and flushes them to disk before returning (one
  /// write for the batch). Throws std::system_error on an I/O failure (the file then holds
  /// every earlier record), std::invalid_argument for a malformed capture.
  void Append(std::span<const Capture> captures);
  void Append(const Capture& capture) { Append(std::span<const Capture>(&capture, 1)); }

  const std::filesystem::path& path() const { return path_; }
  /// Everything in the file: what was there when opened plus what was appended since.
  const BabblingDataset& dataset() const { return dataset_; }
  /// True when the file existed (the session resumes), false when it was created.
  bool resumed() const { return resumed_; }
  /// Where babbling should continue: dataset().next_pose() at opening, then after every
  /// appended capture.
  std::int64_t next_pose() const { return next_pose_; }

 private:
  std::filesystem::path path_;
  BabblingDataset dataset_;
  bool resumed_{false};
  std::int64_t next_pose_{0};
};

// ---------------------------------------------------------------------------------------------
// Coverage.

/// How well a dataset covers the joint box and the images.
struct CoverageSummary {
  struct Joint {
    std::string name;
    double box_min{0.0};  ///< [rad] the range the coverage is measured against
    double box_max{0.0};
    double min{0.0};      ///< [rad] the range the poses span
    double max{0.0};
    double span_fraction{0.0};  ///< (max − min) / (box_max − box_min)
    double bin_fraction{0.0};   ///< fraction of kJointBins equal bins holding a pose
  };
  struct Eye {
    int grid_cols{0};
    int grid_rows{0};
    int observations{0};
    double cell_fraction{0.0};  ///< fraction of the grid's cells holding an observation
    double u_min{0.0};
    double u_max{0.0};
    double v_min{0.0};
    double v_max{0.0};
  };
  static constexpr int kJointBins = 10;
  /// The box filling measure: the joint box cut into kBoxBins^6 cells.
  static constexpr int kBoxBins = 3;

  int poses{0};
  int observations{0};
  std::vector<Joint> joints;           ///< six
  double box_cell_fraction{0.0};       ///< fraction of the kBoxBins^6 cells holding a pose
  std::array<Eye, 2> eyes{};
  /// Observations per marker and eye.
  std::vector<std::array<int, 2>> per_marker;

  /// A few lines for people.
  std::string ToText() const;
};

/// The coverage of `dataset`, joint coverage measured against [box_min, box_max] (6 each; empty
/// spans: the data's own range), image coverage on a grid of `cell_px` square cells.
CoverageSummary SummarizeCoverage(const BabblingDataset& dataset,
                                  std::span<const double> box_min = {},
                                  std::span<const double> box_max = {}, double cell_px = 20.0);

}  // namespace cubreach::control

namespace cubreach::config {
template <>
struct Schema<control::HeldJoint> {
  static void Describe(Fields<control::HeldJoint>* f);
};
template <>
struct Schema<control::DatasetCamera> {
  static void Describe(Fields<control::DatasetCamera>* f);
};
template <>
struct Schema<control::DatasetMarker> {
  static void Describe(Fields<control::DatasetMarker>* f);
};
template <>
struct Schema<control::DatasetHeader> {
  static void Describe(Fields<control::DatasetHeader>* f);
};
}  // namespace cubreach::config
