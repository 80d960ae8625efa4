#include "control/dataset.h"

#include <cstdlib>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_set>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/numeric_table.h"

namespace cubreach::control {

namespace {

constexpr std::string_view kFormat = "cubreach-babbling-dataset";
constexpr int kMaxVersion = 2;
constexpr std::string_view kEndHeader = "# end-header";
constexpr std::string_view kColumnsV1 =
    "pose marker eyes q0 q1 q2 q3 q4 q5 px py pz u_left v_left u_right v_right";
constexpr std::string_view kColumnsV2 =
    "pose marker eyes q0 q1 q2 q3 q4 q5 px py pz u_left v_left u_right v_right "
    "head0 head1 head2 head3 head4 head5";
// Column indices of a row (the head columns only in version 2).
enum Col : int {
  kPose = 0,
  kMarker,
  kEyes,
  kQ0,
  kPx = kQ0 + kNumModelJoints,
  kU0 = kPx + 3,
  kHead0 = kU0 + kFeaturesPerMarker,
  kColumnsHeadFixed = kHead0,
  kColumnsHeadMoving = kHead0 + 6
};

std::size_t Sz(int i) { return static_cast<std::size_t>(i); }

bool AllFinite(std::span<const double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

// Names are identifiers: printable ASCII only, which the header's YAML writes back unchanged
// (a control byte or a stray non-UTF-8 byte came back escaped or replaced, another name).
bool PrintableAscii(std::string_view name) {
  return std::all_of(name.begin(), name.end(), [](char c) { return c >= 0x20 && c <= 0x7e; });
}

// 1-based column where whitespace/comma-separated field `k` of `line` starts.
int FieldColumn(std::string_view line, int k) {
  int field = -1;
  bool in_field = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    const bool sep = c == ' ' || c == '\t' || c == ',' || c == '\r';
    if (!sep && !in_field) {
      ++field;
      if (field == k) return static_cast<int>(i) + 1;
    }
    in_field = !sep;
  }
  return 1;
}

struct Fnv {
  std::uint64_t h{1469598103934665603ull};
  void Bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= b[i];
      h *= 1099511628211ull;
    }
  }
  void Double(double v) {
    if (v == 0.0) v = 0.0;  // one hash for +0 and −0
    Bytes(&v, sizeof v);
  }
  void Int(std::int64_t v) { Bytes(&v, sizeof v); }
  void Text(const std::string& s) {
    Int(static_cast<std::int64_t>(s.size()));
    Bytes(s.data(), s.size());
  }
};

std::string HeaderText(const DatasetHeader& header) {
  const std::string yaml = config::ToYaml(header);
  std::string out;
  std::istringstream in(yaml);
  std::string line;
  while (std::getline(in, line)) out += line.empty() ? "#\n" : "# " + line + "\n";
  out += kEndHeader;
  out += '\n';
  return out;
}

std::string FormatObservation(const Observation& o, bool with_head) {
  const int eyes = (o.seen[0] ? 1 : 0) | (o.seen[1] ? 2 : 0);
  std::string line = fmt::format("{} {} {}", o.pose, o.marker, eyes);
  for (int j = 0; j < kNumModelJoints; ++j) line += fmt::format(" {}", o.q[j]);
  for (double p : o.p_hand_m) line += fmt::format(" {}", p);
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    const bool seen = o.seen[Sz(f / 2)];
    line += fmt::format(" {}", seen ? o.s[Sz(f)] : 0.0);
  }
  if (with_head) {
    for (double h : o.head) line += fmt::format(" {}", h);
  }
  line += '\n';
  return line;
}

// An eye that did not see the marker has no features: they are held as 0, as the file writes
// them, so that what is held, hashed and written agree whatever a caller or a row put there.
void ClearUnseenFeatures(Observation& o) {
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    if (!o.seen[Sz(f / 2)]) o.s[Sz(f)] = 0.0;
  }
}

void CheckObservation(const Observation& o, const DatasetHeader& header) {
  if (o.marker < 0 || o.marker >= static_cast<int>(header.markers.size())) {
    throw std::invalid_argument(fmt::format("observation of marker {}: the dataset has {} markers",
                                            o.marker, header.markers.size()));
  }
  if (!o.seen[0] && !o.seen[1]) {
    throw std::invalid_argument(fmt::format("observation of marker {} at pose {} seen in no eye",
                                            o.marker, o.pose));
  }
  if (o.pose < 0) throw std::invalid_argument(fmt::format("negative pose index {}", o.pose));
  if (!o.q.allFinite() || !AllFinite(o.p_hand_m) || !AllFinite(o.s) || !AllFinite(o.head)) {
    throw std::invalid_argument(
        fmt::format("observation of marker {} at pose {} has a non-finite value", o.marker, o.pose));
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

hal::CameraIntrinsics DatasetCamera::ToIntrinsics() const {
  hal::CameraIntrinsics k;
  hal::CopyPinhole(*this, &k);
  return k;
}

DatasetCamera DatasetCamera::FromIntrinsics(const hal::CameraIntrinsics& k) {
  DatasetCamera camera;
  hal::CopyPinhole(k, &camera);
  return camera;
}

std::optional<std::string> DatasetHeader::Difference(const DatasetHeader& other,
                                                     double tolerance) const {
  auto close = [tolerance](double a, double b) { return std::fabs(a - b) <= tolerance; };
  if (head_moves() != other.head_moves()) {
    return fmt::format("the head {} vs {}", head_moves() ? "moving" : "held",
                       other.head_moves() ? "moving" : "held");
  }
  if (joint_names != other.joint_names) {
    return fmt::format("joint names [{}] vs [{}]", fmt::join(joint_names, ", "),
                       fmt::join(other.joint_names, ", "));
  }
  if (held_joint.name != other.held_joint.name ||
      !close(held_joint.position_rad, other.held_joint.position_rad)) {
    return fmt::format("held joint {} = {} rad vs {} = {} rad", held_joint.name,
                       held_joint.position_rad, other.held_joint.name,
                       other.held_joint.position_rad);
  }
  for (std::size_t i = 0; i < head_rad.size(); ++i) {
    if (!close(head_rad[i], other.head_rad[i])) {
      return fmt::format("head joint {}: {} rad vs {} rad", i, head_rad[i], other.head_rad[i]);
    }
  }
  for (std::size_t i = 0; i < torso_rad.size(); ++i) {
    if (!close(torso_rad[i], other.torso_rad[i])) {
      return fmt::format("torso joint {}: {} rad vs {} rad", i, torso_rad[i], other.torso_rad[i]);
    }
  }
  if (cameras.size() != other.cameras.size()) return std::string("number of cameras");
  for (std::size_t e = 0; e < cameras.size(); ++e) {
    const DatasetCamera& a = cameras[e];
    const DatasetCamera& b = other.cameras[e];
    if (a.width != b.width || a.height != b.height || !close(a.fx, b.fx) || !close(a.fy, b.fy) ||
        !close(a.cx, b.cx) || !close(a.cy, b.cy)) {
      return fmt::format("camera {}: {}×{} f ({}, {}) c ({}, {}) vs {}×{} f ({}, {}) c ({}, {})",
                         e == 0 ? "left" : "right", a.width, a.height, a.fx, a.fy, a.cx, a.cy,
                         b.width, b.height, b.fx, b.fy, b.cx, b.cy);
    }
  }
  if (markers.size() != other.markers.size()) {
    return fmt::format("{} markers vs {}", markers.size(), other.markers.size());
  }
  for (std::size_t m = 0; m < markers.size(); ++m) {
    const DatasetMarker& a = markers[m];
    const DatasetMarker& b = other.markers[m];
    bool same = a.name == b.name;
    for (std::size_t k = 0; k < 3; ++k) same = same && close(a.p_hand_m[k], b.p_hand_m[k]);
    if (!same) {
      return fmt::format("marker {}: {} at ({}) vs {} at ({})", m, a.name,
                         fmt::join(a.p_hand_m, ", "), b.name, fmt::join(b.p_hand_m, ", "));
    }
  }
  return std::nullopt;
}

void DatasetHeader::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("dataset header: " + what);
  };
  if (format != kFormat) fail(fmt::format("format must be '{}', got '{}'", kFormat, format));
  if (version < 1 || version > kMaxVersion) {
    fail(fmt::format("version {} is not supported (only 1 and {})", version, kMaxVersion));
  }
  if (columns != (head_moves() ? kColumnsV2 : kColumnsV1)) {
    fail(fmt::format("version {} has the columns '{}', not '{}'", version,
                     head_moves() ? kColumnsV2 : kColumnsV1, columns));
  }
  if (joint_names.size() != Sz(kNumModelJoints)) {
    fail(fmt::format("expected {} joint names, got {}", kNumModelJoints, joint_names.size()));
  }
  if (cameras.size() != 2) fail(fmt::format("expected 2 cameras, got {}", cameras.size()));
  for (const DatasetCamera& c : cameras) {
    if (c.width <= 0 || c.height <= 0 || !(c.fx > 0) || !(c.fy > 0) || !std::isfinite(c.cx) ||
        !std::isfinite(c.cy) || !std::isfinite(c.fx) || !std::isfinite(c.fy)) {
      fail("a camera has a non-positive size or focal length, or a non-finite value");
    }
  }
  if (markers.empty() || markers.size() > Sz(kMaxMarkers)) {
    fail(fmt::format("expected 1 to {} markers, got {}", kMaxMarkers, markers.size()));
  }
  // Said by its place, not its text: the name itself is what cannot be printed.
  auto require_printable = [&fail](const std::string& name, const std::string& what) {
    if (!PrintableAscii(name)) fail(what + " has a character that is not printable ASCII");
  };
  require_printable(robot, "the robot name");
  require_printable(held_joint.name, "the held joint's name");
  for (std::size_t j = 0; j < joint_names.size(); ++j) {
    require_printable(joint_names[j], fmt::format("joint name {}", j));
  }
  for (std::size_t m = 0; m < markers.size(); ++m) {
    require_printable(markers[m].name, fmt::format("marker {}'s name", m));
    if (!AllFinite(markers[m].p_hand_m)) {
      fail("marker " + markers[m].name + " has a non-finite position");
    }
  }
  if (!AllFinite(head_rad) || !AllFinite(torso_rad) || !std::isfinite(held_joint.position_rad)) {
    fail("a non-finite joint angle");
  }
}

void DatasetHeader::SetHeadMoves(bool moves) {
  version = moves ? 2 : 1;
  columns = moves ? kColumnsV2 : kColumnsV1;
}

// ---------------------------------------------------------------------------------------------

BabblingDataset::BabblingDataset(DatasetHeader header, std::string source)
    : header_(std::move(header)), source_(std::move(source)) {
  header_.Validate();
}

void BabblingDataset::Add(Observation observation) {
  if (!header_.head_moves()) observation.head = header_.head_rad;
  CheckObservation(observation, header_);
  ClearUnseenFeatures(observation);
  observations_.push_back(std::move(observation));
}

void BabblingDataset::Add(const Capture& capture) {
  if (capture.num_markers != num_markers()) {
    throw std::invalid_argument(fmt::format("capture of pose {} has {} markers, the dataset {}",
                                            capture.pose, capture.num_markers, num_markers()));
  }
  for (int m = 0; m < capture.num_markers; ++m) {
    const MarkerCapture& mc = capture.markers[Sz(m)];
    if (!mc.seen[0] && !mc.seen[1]) continue;
    Observation o;
    o.pose = capture.pose;
    o.marker = m;
    o.seen = mc.seen;
    for (int j = 0; j < kNumModelJoints; ++j) o.q[j] = capture.q[Sz(j)];
    o.p_hand_m = header_.markers[Sz(m)].p_hand_m;
    o.head = capture.head;
    for (int e = 0; e < 2; ++e) {
      o.s[Sz(2 * e)] = mc.seen[Sz(e)] ? mc.u_px[Sz(e)] : 0.0;
      o.s[Sz(2 * e + 1)] = mc.seen[Sz(e)] ? mc.v_px[Sz(e)] : 0.0;
    }
    Add(std::move(o));
  }
}

int BabblingDataset::num_poses() const {
  std::unordered_set<std::int64_t> poses;
  for (const Observation& o : observations_) poses.insert(o.pose);
  return static_cast<int>(poses.size());
}

std::int64_t BabblingDataset::next_pose() const {
  std::int64_t next = 0;
  for (const Observation& o : observations_) next = std::max(next, o.pose + 1);
  return next;
}

std::string BabblingDataset::Hash() const {
  Fnv f;
  for (const std::string& n : header_.joint_names) f.Text(n);
  f.Double(header_.held_joint.position_rad);
  for (double v : header_.head_rad) f.Double(v);
  for (double v : header_.torso_rad) f.Double(v);
  for (const DatasetCamera& c : header_.cameras) {
    f.Int(c.width);
    f.Int(c.height);
    for (double v : {c.fx, c.fy, c.cx, c.cy}) f.Double(v);
  }
  for (const DatasetMarker& m : header_.markers) {
    f.Text(m.name);
    for (double v : m.p_hand_m) f.Double(v);
  }
  f.Int(static_cast<std::int64_t>(observations_.size()));
  for (const Observation& o : observations_) {
    f.Int(o.pose);
    f.Int(o.marker);
    f.Int((o.seen[0] ? 1 : 0) | (o.seen[1] ? 2 : 0));
    for (int j = 0; j < kNumModelJoints; ++j) f.Double(o.q[j]);
    for (double v : o.s) f.Double(v);
    // Only a moving head's rows add it: a version-1 dataset keeps the hash it always had.
    if (header_.head_moves()) {
      for (double v : o.head) f.Double(v);
    }
  }
  return fmt::format("{:016x}", f.h);
}

std::string BabblingDataset::FormatObservations(std::span<const Observation> observations,
                                                bool with_head) {
  std::string out;
  out.reserve(observations.size() * (with_head ? 260 : 180));
  for (const Observation& o : observations) out += FormatObservation(o, with_head);
  return out;
}

std::string BabblingDataset::ToText() const {
  return HeaderText(header_) + FormatObservations(observations_, header_.head_moves());
}

// ---------------------------------------------------------------------------------------------
// Loading.

BabblingDataset ParseBabblingDataset(std::string_view text, const std::string& source) {
  BabblingDataset out;
  out.source_ = source;
  // A last line without its newline is a record whose write was interrupted.
  std::string_view body_text = text;
  int torn_line = 0;
  if (!text.empty() && text.back() != '\n') {
    const std::size_t last_nl = text.rfind('\n');
    body_text = last_nl == std::string_view::npos ? std::string_view{} : text.substr(0, last_nl + 1);
    torn_line = static_cast<int>(std::count(body_text.begin(), body_text.end(), '\n')) + 1;
  }

  // Header: the leading "# " lines up to "# end-header".
  std::string yaml;
  int line_no = 0;
  std::size_t pos = 0;
  bool ended = false;
  while (pos < body_text.size()) {
    const std::size_t nl = body_text.find('\n', pos);
    std::string_view line = body_text.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++line_no;
    pos = nl + 1;
    if (line == kEndHeader) {
      ended = true;
      break;
    }
    if (line.empty() || line[0] != '#') {
      throw DatasetError(source, line_no, 1,
                         line_no == 1 ? std::string("not a babbling dataset: expected the header "
                                                    "line '# format: cubreach-babbling-dataset'")
                                      : std::string("the header ends without '# end-header'"));
    }
    if (line.size() >= 2 && line[1] != ' ') {
      throw DatasetError(source, line_no, 2, "a header line starts with '# '");
    }
    yaml += line.size() > 2 ? std::string(line.substr(2)) : std::string();
    yaml += '\n';
  }
  if (!ended) {
    if (torn_line != 0 && line_no + 1 == torn_line) {
      throw DatasetError(source, torn_line, 1, "the header is incomplete (the file is cut short)");
    }
    throw DatasetError(source, std::max(line_no, 1), 1,
                       line_no == 0 ? "empty file: expected a babbling dataset header"
                                    : "the header ends without '# end-header'");
  }
  try {
    out.header_ = config::LoadString<DatasetHeader>(yaml, source);
  } catch (const config::ConfigError& e) {
    // Header line L of the YAML is line L of the file; its columns are shifted by "# ".
    throw DatasetError(source, std::max(e.line(), 1), e.column() > 0 ? e.column() + 2 : 1,
                       e.key().empty() ? e.message() : e.key() + ": " + e.message());
  }
  try {
    out.header_.Validate();
  } catch (const std::invalid_argument& e) {
    throw DatasetError(source, 1, 1, e.what());
  }
  const int header_lines = line_no;

  // Body.
  files::NumericTable table;
  {
    std::string padded(Sz(header_lines), '\n');  // keep the file's line numbers
    padded.append(body_text.substr(pos));
    std::istringstream in(padded);
    files::TableOptions options;
    options.exact_cols = out.header_.head_moves() ? kColumnsHeadMoving : kColumnsHeadFixed;
    options.allow_empty = true;
    try {
      table = files::ParseNumericTable(in, source, options);
    } catch (const files::TableError& e) {
      std::string message = e.what();
      const std::string prefix = fmt::format("{}:{}:{}: ", e.source(), e.line(), e.column());
      if (message.starts_with(prefix)) message = message.substr(prefix.size());
      throw DatasetError(source, e.line(), e.column(), message);
    }
  }
  // Lines of the body, for the column of a field in semantic errors.
  std::vector<std::string_view> lines;
  {
    std::size_t p = 0;
    while (p < body_text.size()) {
      const std::size_t nl = body_text.find('\n', p);
      lines.push_back(body_text.substr(p, nl - p));
      p = nl + 1;
    }
  }
  const DatasetHeader& h = out.header_;
  std::set<std::pair<std::int64_t, int>> seen_pairs;
  out.observations_.reserve(Sz(table.num_rows));
  for (int r = 0; r < table.num_rows; ++r) {
    const int line = table.source_lines[Sz(r)];
    const std::string_view text_line = line - 1 < static_cast<int>(lines.size()) ? lines[Sz(line - 1)] : "";
    auto fail = [&](int col, const std::string& message) {
      throw DatasetError(source, line, FieldColumn(text_line, col), message);
    };
    auto integer = [&](int col, double lo, double hi, const char* what) {
      const double v = table.at(r, col);
      if (v != std::floor(v) || v < lo || v > hi) {
        fail(col, fmt::format("{} must be an integer in [{}, {}], got {}", what, lo, hi, v));
      }
      return static_cast<std::int64_t>(v);
    };
    Observation o;
    o.line = line;
    o.pose = integer(kPose, 0, 9.0e15, "the pose index");
    o.marker = static_cast<int>(integer(kMarker, 0, static_cast<double>(h.markers.size()) - 1, "the marker index"));
    const std::int64_t eyes = integer(kEyes, 1, 3, "eyes (1 left, 2 right, 3 both)");
    o.seen = {(eyes & 1) != 0, (eyes & 2) != 0};
    for (int j = 0; j < kNumModelJoints; ++j) o.q[j] = table.at(r, kQ0 + j);
    for (int k = 0; k < 3; ++k) {
      o.p_hand_m[Sz(k)] = table.at(r, kPx + k);
      const double expected = h.markers[Sz(o.marker)].p_hand_m[Sz(k)];
      if (std::fabs(o.p_hand_m[Sz(k)] - expected) > 1e-9) {
        fail(kPx + k, fmt::format("marker {} ({}) is at {} m along {} in the header, the row says {}",
                                  o.marker, h.markers[Sz(o.marker)].name, expected, "xyz"[k],
                                  o.p_hand_m[Sz(k)]));
      }
    }
    for (int f = 0; f < kFeaturesPerMarker; ++f) o.s[Sz(f)] = table.at(r, kU0 + f);
    for (int i = 0; i < 6; ++i) {
      o.head[Sz(i)] = h.head_moves() ? table.at(r, kHead0 + i) : h.head_rad[Sz(i)];
    }
    ClearUnseenFeatures(o);
    if (!seen_pairs.insert({o.pose, o.marker}).second) {
      fail(kPose, fmt::format("pose {} has marker {} twice", o.pose, o.marker));
    }
    out.observations_.push_back(o);
  }
  if (torn_line != 0) {
    // The torn line may belong to the last pose (a pose is several lines, appended together):
    // that pose is then incomplete and dropped too, so that a resumed session visits it again.
    // When the torn line's pose cannot be read, the last pose is dropped to be safe.
    const std::string_view torn = text.substr(body_text.size());
    const std::size_t end_of_token = torn.find_first_of(" \t");
    std::int64_t torn_pose = -1;
    if (end_of_token != std::string_view::npos) {
      const std::string token(torn.substr(0, end_of_token));
      char* end = nullptr;
      const long long v = std::strtoll(token.c_str(), &end, 10);
      if (end != token.c_str() && *end == '\0') torn_pose = v;
    }
    out.complete_lines_ = torn_line - 1;
    std::string dropped;
    if (!out.observations_.empty()) {
      const std::int64_t last = out.observations_.back().pose;
      if (torn_pose < 0 || torn_pose == last) {
        std::size_t first = out.observations_.size();
        while (first > 0 && out.observations_[first - 1].pose == last) --first;
        out.complete_lines_ = out.observations_[first].line - 1;
        out.observations_.erase(out.observations_.begin() + static_cast<std::ptrdiff_t>(first),
                                out.observations_.end());
        dropped = fmt::format(", with the rest of pose {} (lines {}–{})", last,
                              out.complete_lines_ + 1, torn_line - 1);
      }
    }
    out.warnings_.push_back(fmt::format(
        "{}:{}: the last record has no end of line (an interrupted write); it was ignored{}",
        source, torn_line, dropped));
  }
  return out;
}

BabblingDataset LoadBabblingDataset(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path.string(), 0, 0, "cannot open the dataset file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw DatasetError(path.string(), 0, 0, "read error");
  return ParseBabblingDataset(text.str(), path.string());
}

void SaveBabblingDataset(const std::filesystem::path& path, const BabblingDataset& dataset) {
  files::WriteFileAtomically(path, dataset.ToText());
}

// ---------------------------------------------------------------------------------------------

DatasetWriter::DatasetWriter(const std::filesystem::path& path, const DatasetHeader& header)
    : path_(path) {
  header.Validate();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    dataset_ = BabblingDataset(header, path.string());
    files::WriteFileAtomically(path, dataset_.ToText());
    next_pose_ = 0;
    return;
  }
  resumed_ = true;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path.string(), 0, 0, "cannot open the dataset file for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  dataset_ = ParseBabblingDataset(text, path.string());
  if (std::optional<std::string> diff = dataset_.header().Difference(header, 1e-9)) {
    throw std::runtime_error(fmt::format(
        "{}: cannot resume: the file was babbled with another set-up ({}); use another file",
        path.string(), *diff));
  }
  if (dataset_.complete_lines() > 0) {
    // Drop the torn record (and its pose) so that the next append starts on a line of its own.
    std::size_t keep = 0;
    for (int l = 0; l < dataset_.complete_lines(); ++l) keep = text.find('\n', keep) + 1;
    files::WriteFileAtomically(path, std::string_view(text).substr(0, keep));
  }
  next_pose_ = dataset_.next_pose();
}

void DatasetWriter::Append(std::span<const Capture> captures) {
  BabblingDataset batch(dataset_.header(), path_.string());
  std::int64_t next = next_pose_;
  for (const Capture& c : captures) {
    batch.Add(c);
    next = std::max(next, c.pose + 1);
  }
  if (!batch.observations().empty()) {
    files::AppendDurably(path_, BabblingDataset::FormatObservations(
                                    batch.observations(), dataset_.header().head_moves()));
    for (const Observation& o : batch.observations()) dataset_.Add(o);
  }
  next_pose_ = next;
}

// ---------------------------------------------------------------------------------------------
// Coverage.

CoverageSummary SummarizeCoverage(const BabblingDataset& dataset, std::span<const double> box_min,
                                  std::span<const double> box_max, double cell_px) {
  CoverageSummary c;
  const auto& obs = dataset.observations();
  c.observations = static_cast<int>(obs.size());
  // One joint vector per pose.
  std::map<std::int64_t, JointVector> poses;
  for (const Observation& o : obs) poses.emplace(o.pose, o.q);
  c.poses = static_cast<int>(poses.size());
  const auto& names = dataset.header().joint_names;
  c.joints.resize(Sz(kNumModelJoints));
  for (int j = 0; j < kNumModelJoints; ++j) {
    CoverageSummary::Joint& jc = c.joints[Sz(j)];
    jc.name = Sz(j) < names.size() ? names[Sz(j)] : fmt::format("q{}", j);
    jc.min = std::numeric_limits<double>::infinity();
    jc.max = -std::numeric_limits<double>::infinity();
    for (const auto& [pose, q] : poses) {
      jc.min = std::min(jc.min, q[j]);
      jc.max = std::max(jc.max, q[j]);
    }
    if (poses.empty()) jc.min = jc.max = 0.0;
    const bool given = box_min.size() == Sz(kNumModelJoints) && box_max.size() == Sz(kNumModelJoints);
    jc.box_min = given ? box_min[Sz(j)] : jc.min;
    jc.box_max = given ? box_max[Sz(j)] : jc.max;
  }
  auto bin = [&](int j, double q, int bins) {
    const CoverageSummary::Joint& jc = c.joints[Sz(j)];
    const double w = jc.box_max - jc.box_min;
    if (!(w > 0.0)) return 0;
    const int b = static_cast<int>(std::floor((q - jc.box_min) / w * bins));
    return std::clamp(b, 0, bins - 1);
  };
  for (int j = 0; j < kNumModelJoints; ++j) {
    CoverageSummary::Joint& jc = c.joints[Sz(j)];
    const double w = jc.box_max - jc.box_min;
    jc.span_fraction = w > 0.0 ? std::clamp((jc.max - jc.min) / w, 0.0, 1.0) : 0.0;
    std::vector<bool> hit(Sz(CoverageSummary::kJointBins), false);
    for (const auto& [pose, q] : poses) hit[Sz(bin(j, q[j], CoverageSummary::kJointBins))] = true;
    jc.bin_fraction = poses.empty() ? 0.0
                                    : static_cast<double>(std::count(hit.begin(), hit.end(), true)) /
                                          CoverageSummary::kJointBins;
  }
  {
    std::unordered_set<int> cells;
    for (const auto& [pose, q] : poses) {
      int cell = 0;
      for (int j = 0; j < kNumModelJoints; ++j) cell = cell * CoverageSummary::kBoxBins + bin(j, q[j], CoverageSummary::kBoxBins);
      cells.insert(cell);
    }
    int total = 1;
    for (int j = 0; j < kNumModelJoints; ++j) total *= CoverageSummary::kBoxBins;
    c.box_cell_fraction = static_cast<double>(cells.size()) / total;
  }
  c.per_marker.assign(Sz(dataset.num_markers()), {0, 0});
  for (int e = 0; e < 2; ++e) {
    CoverageSummary::Eye& ec = c.eyes[Sz(e)];
    const DatasetCamera& cam = dataset.header().cameras[Sz(e)];
    ec.grid_cols = std::max(1, static_cast<int>(std::ceil(cam.width / cell_px)));
    ec.grid_rows = std::max(1, static_cast<int>(std::ceil(cam.height / cell_px)));
    std::vector<bool> hit(Sz(ec.grid_cols * ec.grid_rows), false);
    ec.u_min = ec.v_min = std::numeric_limits<double>::infinity();
    ec.u_max = ec.v_max = -std::numeric_limits<double>::infinity();
    for (const Observation& o : obs) {
      if (!o.seen[Sz(e)]) continue;
      ++ec.observations;
      ++c.per_marker[Sz(o.marker)][Sz(e)];
      const double u = o.s[Sz(2 * e)];
      const double v = o.s[Sz(2 * e + 1)];
      ec.u_min = std::min(ec.u_min, u);
      ec.u_max = std::max(ec.u_max, u);
      ec.v_min = std::min(ec.v_min, v);
      ec.v_max = std::max(ec.v_max, v);
      const int cu = std::clamp(static_cast<int>(std::floor((u + 0.5) / cell_px)), 0, ec.grid_cols - 1);
      const int cv = std::clamp(static_cast<int>(std::floor((v + 0.5) / cell_px)), 0, ec.grid_rows - 1);
      hit[Sz(cv * ec.grid_cols + cu)] = true;
    }
    if (ec.observations == 0) ec.u_min = ec.u_max = ec.v_min = ec.v_max = 0.0;
    ec.cell_fraction = static_cast<double>(std::count(hit.begin(), hit.end(), true)) /
                       static_cast<double>(hit.size());
  }
  return c;
}

std::string CoverageSummary::ToText() const {
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  std::string out = fmt::format("{} poses, {} observations; joint box {}^6 cells filled: {:.1f} %\n",
                                poses, observations, kBoxBins, 100.0 * box_cell_fraction);
  for (const Joint& j : joints) {
    out += fmt::format("  {:<18} [{:7.1f}, {:7.1f}] deg of [{:7.1f}, {:7.1f}]: span {:5.1f} %, "
                       "{} bins filled {:5.1f} %\n",
                       j.name, j.min * kDeg, j.max * kDeg, j.box_min * kDeg, j.box_max * kDeg,
                       100.0 * j.span_fraction, kJointBins, 100.0 * j.bin_fraction);
  }
  for (int e = 0; e < 2; ++e) {
    const Eye& ec = eyes[Sz(e)];
    out += fmt::format("  {} eye: {} observations, u [{:.0f}, {:.0f}] v [{:.0f}, {:.0f}] px, "
                       "{}×{} grid cells filled {:.1f} %\n",
                       e == 0 ? "left" : "right", ec.observations, ec.u_min, ec.u_max, ec.v_min,
                       ec.v_max, ec.grid_cols, ec.grid_rows, 100.0 * ec.cell_fraction);
  }
  return out;
}

}  // namespace cubreach::control

namespace cubreach::config {

void Schema<control::HeldJoint>::Describe(Fields<control::HeldJoint>* f) {
  using H = control::HeldJoint;
  f->Add("name", &H::name, "The joint held fixed (not a model input)", NonEmpty{});
  f->Add("position_rad", &H::position_rad, "Where it is held [rad]");
}

void Schema<control::DatasetCamera>::Describe(Fields<control::DatasetCamera>* f) {
  using C = control::DatasetCamera;
  f->Add("width", &C::width, "Image width [px]", Range(1, 100000));
  f->Add("height", &C::height, "Image height [px]", Range(1, 100000));
  f->Add("fx", &C::fx, "Focal length along u [px]", Positive{});
  f->Add("fy", &C::fy, "Focal length along v [px]", Positive{});
  f->Add("cx", &C::cx, "Principal point u [px]");
  f->Add("cy", &C::cy, "Principal point v [px]");
}

void Schema<control::DatasetMarker>::Describe(Fields<control::DatasetMarker>* f) {
  using M = control::DatasetMarker;
  f->Add("name", &M::name, "Marker name", Required{}, NonEmpty{});
  f->Add("p_hand_m", &M::p_hand_m, "Position in the hand frame [m]", Required{});
}

void Schema<control::DatasetHeader>::Describe(Fields<control::DatasetHeader>* f) {
  using H = control::DatasetHeader;
  f->Add("format", &H::format, "Always cubreach-babbling-dataset", Required{},
         [](const std::string& v) -> std::optional<std::string> {
           if (v == "cubreach-babbling-dataset") return std::nullopt;
           return fmt::format("expected 'cubreach-babbling-dataset', got '{}'", v);
         });
  f->Add("version", &H::version, "Format version: 1 the head held, 2 the head moving",
         Required{}, Range(1, 2));
  f->Add("robot", &H::robot, "The robot or scenario babbled with");
  f->Add("joint_names", &H::joint_names, "The six model joints q0 … q5", Required{},
         [](const std::vector<std::string>& v) -> std::optional<std::string> {
           if (v.size() == 6) return std::nullopt;
           return fmt::format("expected 6 joint names, got {}", v.size());
         });
  f->Add("held_joint", &H::held_joint, "The joint held fixed while babbling");
  f->Add("head_rad", &H::head_rad,
         "Head board angles while babbling (version 1), the reference view (version 2) [rad]",
         Required{});
  f->Add("torso_rad", &H::torso_rad, "Torso board angles while babbling [rad]");
  f->Add("cameras", &H::cameras, "Left and right camera", Required{},
         [](const std::vector<control::DatasetCamera>& v) -> std::optional<std::string> {
           if (v.size() == 2) return std::nullopt;
           return fmt::format("expected 2 cameras (left, right), got {}", v.size());
         });
  f->Add("markers", &H::markers, "The hand markers, in marker-index order", Required{},
         [](const std::vector<control::DatasetMarker>& v) -> std::optional<std::string> {
           if (!v.empty() && v.size() <= static_cast<std::size_t>(control::kMaxMarkers)) {
             return std::nullopt;
           }
           return fmt::format("expected 1 to {} markers, got {}", control::kMaxMarkers, v.size());
         });
  f->Add("columns", &H::columns, "The row layout (fixed by the version)",
         [](const std::string& v) -> std::optional<std::string> {
           if (v == control::kColumnsV1 || v == control::kColumnsV2) return std::nullopt;
           return fmt::format("expected '{}' (version 1) or '{}' (version 2)",
                              control::kColumnsV1, control::kColumnsV2);
         });
}

}  // namespace cubreach::config
