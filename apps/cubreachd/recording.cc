#include "apps/cubreachd/recording.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cubreachd/mcap_recording.h"
#include "core/atomic_file.h"
#include "core/config_schema.h"
#include "hal/robot.h"
#include "rt/clock.h"

namespace cubreach::daemon {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A path in a reply or the log is quoted at most this long (escaped where not printable).
constexpr std::size_t kMaxQuotedPathBytes = 256;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kTable = app::kRecordingTable;
constexpr const char* kMcap = app::kRecordingMcap;
constexpr const char* kMeta = app::kRecordingMetaFile;

// "m0_l_u" … "m4_r_v": marker, eye, coordinate (control::FeatureIndex order).
std::string FeatureName(std::size_t i) {
  const auto per_marker = static_cast<std::size_t>(control::kFeaturesPerMarker);
  const std::size_t m = i / per_marker, f = i % per_marker;
  return fmt::format("m{}_{}_{}", m, f < 2 ? "l" : "r", f % 2 == 0 ? "u" : "v");
}

std::string Utc(std::chrono::system_clock::time_point t, const char* format) {
  const std::time_t seconds = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char text[64];
  std::strftime(text, sizeof(text), format, &tm);
  return text;
}

}  // namespace

void SampleTelemetry(const control::TelemetryRecord& record, ActivitySample* sample) {
  for (std::size_t i = 0; i < sample->features.size(); ++i) {
    const bool controlled = record.weights[i] > 0.0;
    sample->features[i] = record.estimate[i];
    sample->targets[i] = controlled ? record.target[i] : kNaN;
    sample->errors[i] = controlled ? record.target[i] - record.estimate[i] : kNaN;
  }
  sample->commanding = record.commanding;
  sample->arm_command = record.arm_command;
  sample->head_command = record.head_command;
  sample->new_frame = record.new_frame;
  sample->record_cycle = record.cycle;
  sample->ball = record.p_RootBall;
  sample->markers = record.p_RootMarkers;
}

DaemonRecorder::DaemonRecorder(const std::vector<hal::JointGroup*>& groups, RecordingSetup setup)
    : groups_(groups),
      setup_(std::move(setup)),
      recorder_(std::make_unique<CycleRecorder>()),
      every_(static_cast<std::uint64_t>(std::max(1, setup_.every_n_cycles))) {
  (void)rt::RealtimeOffsetNanos();  // read once, before the loop runs (the MCAP's stamps)
  row_.fill(kNaN);
  auto add = [&](std::string name, const char* unit) {
    columns_.push_back(std::move(name));
    units_.emplace_back(unit);
  };
  add("cycle", "1");
  add("t_s", "s");
  add("state", "supervisor state (recording.json: state_names)");
  add("fault", "fault cause (recording.json: fault_causes)");
  arm_group_ = head_group_ = groups_.size();
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    if (groups_[g]->name() == hal::kRightArm) arm_group_ = g;
    if (groups_[g]->name() == hal::kHead) head_group_ = g;
    const std::size_t n = std::min(groups_[g]->num_joints(), kMaxRecordedJoints - channels_.size());
    for (std::size_t j = 0; j < n; ++j) channels_.push_back({g, j});
  }
  // Per group: positions, then velocities, then set-points.
  for (std::size_t begin = 0; begin < channels_.size();) {
    const std::size_t g = channels_[begin].group;
    std::size_t end = begin;
    while (end < channels_.size() && channels_[end].group == g) ++end;
    const std::string& name = groups_[g]->name();
    for (const auto& [what, unit] : {std::pair{"q", "rad"}, {"qd", "rad/s"}, {"qref", "rad"}}) {
      for (std::size_t c = begin; c < end; ++c) {
        add(fmt::format("{}_{}{}", name, what, channels_[c].joint), unit);
      }
    }
    begin = end;
  }
  for (const char* suffix : {"", "_target", "_error"}) {
    for (std::size_t i = 0; i < kNumRecordedFeatures; ++i) add(FeatureName(i) + suffix, "px");
  }
  add("new_frame", "1 when a frame's detections arrived in this row's cycle");
  for (const char* axis : {"x", "y", "z"}) {
    add(fmt::format("ball_{}", axis), "m (root frame; NaN while the ball is unknown)");
  }
  for (std::size_t m = 0; m < kNumRecordedMarkers; ++m) {
    for (const char* axis : {"x", "y", "z"}) {
      add(fmt::format("m{}_{}", m, axis), "m (root frame, this row's frame; NaN when unseen)");
    }
  }
  // Each phase's time (DaemonCycle::Run; the telemetry's up to the recorder's call). Readers
  // take columns by name: a recording from before them has none.
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) {
    add(fmt::format("phase_{}_us", ToString(static_cast<CyclePhase>(p))), "us");
  }
  add("wake_latency_us", "us");
  add("compute_us", "us");
  add("overrun", "1 when the cycle ended after the next deadline");
  add("missed_periods", "periods skipped before the cycle");
}

DaemonRecorder::~DaemonRecorder() {
  if (recording()) {
    try {
      Stop(/*loop_running=*/false);
    } catch (const std::exception& e) {
      spdlog::error("cubreachd: recording: {}", e.what());
    }
  }
}

void DaemonRecorder::Observe(const rt::CycleInfo& info, const DaemonCycle& cycle,
                             std::int64_t work_end_ns, const control::TelemetryRecord* record) {
  if (record != nullptr) SampleTelemetry(*record, &activity_);
  Record(info, cycle, work_end_ns, record != nullptr ? &activity_ : nullptr);
}

void DaemonRecorder::Record(const rt::CycleInfo& info, const DaemonCycle& cycle,
                            std::int64_t now_ns, const ActivitySample* activity) {
  if (!recorder_->active()) return;
  const std::uint64_t session = session_.load(std::memory_order_relaxed);
  if (session != seen_session_) {
    seen_session_ = session;
    t0_ns_.store(info.deadline_ns, std::memory_order_relaxed);  // the ring publishes it
    first_cycle_ = info.cycle;
  }
  if ((info.cycle - first_cycle_) % every_ != 0) return;

  CycleRecorder::Row& r = row_;
  std::size_t c = 0;
  r[c++] = static_cast<double>(info.cycle);
  r[c++] = static_cast<double>(info.deadline_ns - t0_ns_.load(std::memory_order_relaxed)) * 1e-9;
  r[c++] = static_cast<double>(cycle.supervisor().state());
  r[c++] = static_cast<double>(cycle.monitor().fault().cause);
  const std::span<const hal::JointState> states = cycle.joint_states();
  for (std::size_t begin = 0; begin < channels_.size();) {
    const std::size_t g = channels_[begin].group;
    std::size_t end = begin;
    while (end < channels_.size() && channels_[end].group == g) ++end;
    const hal::JointState& s = states[g];
    for (std::size_t k = begin; k < end; ++k) r[c++] = s.position[channels_[k].joint];
    for (std::size_t k = begin; k < end; ++k) r[c++] = s.velocity[channels_[k].joint];
    std::span<const double> setpoints = cycle.position_setpoints(g);
    if (setpoints.empty() && activity != nullptr && activity->commanding) {
      if (g == arm_group_) setpoints = activity->arm_command;
      if (g == head_group_) setpoints = activity->head_command;
    }
    for (std::size_t k = begin; k < end; ++k) {
      const std::size_t j = channels_[k].joint;
      r[c++] = j < setpoints.size() ? setpoints[j] : kNaN;
    }
    begin = end;
  }
  for (const auto* values :
       {activity ? &activity->features : nullptr, activity ? &activity->targets : nullptr,
        activity ? &activity->errors : nullptr}) {
    for (std::size_t i = 0; i < kNumRecordedFeatures; ++i) r[c++] = values ? (*values)[i] : kNaN;
  }
  // A frame once, in the first row that sees its record.
  const bool frame =
      activity != nullptr && activity->new_frame && activity->record_cycle != last_frame_record_;
  if (frame) last_frame_record_ = activity->record_cycle;
  r[c++] = frame ? 1.0 : 0.0;
  for (std::size_t k = 0; k < 3; ++k) r[c++] = activity ? activity->ball[k] : kNaN;
  for (std::size_t m = 0; m < kNumRecordedMarkers; ++m) {
    for (std::size_t k = 0; k < 3; ++k) r[c++] = frame ? activity->markers[m][k] : kNaN;
  }
  const std::span<const std::int64_t> phases = cycle.phase_ns();
  for (std::size_t p = 0; p < kNumCyclePhases; ++p) r[c++] = static_cast<double>(phases[p]) * 1e-3;
  r[c++] = static_cast<double>(info.wake_ns - info.deadline_ns) * 1e-3;
  r[c++] = static_cast<double>(now_ns - info.wake_ns) * 1e-3;
  r[c++] = now_ns > info.deadline_ns + info.period_ns ? 1.0 : 0.0;
  r[c++] = static_cast<double>(info.missed_periods);
  (void)recorder_->Push(r);
}

json DaemonRecorder::Meta(bool complete, const rt::RecorderSummary* summary) const {
  json columns = json::array();
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    json column = {{"name", columns_[i]}, {"unit", units_[i]}};
    if (summary != nullptr && i < summary->columns_with_data.size()) {
      column["has_data"] = static_cast<bool>(summary->columns_with_data[i]);
    }
    columns.push_back(std::move(column));
  }
  json groups = json::array();
  for (std::size_t g = 0; g < groups_.size(); ++g) {
    const std::size_t recorded = static_cast<std::size_t>(std::count_if(
        channels_.begin(), channels_.end(), [&](const Channel& ch) { return ch.group == g; }));
    json names = json::array();
    for (const std::string& n : groups_[g]->joint_names()) names.push_back(n);
    groups.push_back({{"name", groups_[g]->name()},
                      {"joints", groups_[g]->num_joints()},
                      {"recorded_joints", recorded},
                      {"joint_names", std::move(names)}});
  }
  json states = json::array();
  for (int s = 0; s < kNumSupervisorStates; ++s) {
    states.push_back(ToString(static_cast<SupervisorState>(s)));
  }
  json causes = json::array();
  for (int f = 0; f < control::kNumFaultCauses; ++f) {
    causes.push_back(control::ToString(static_cast<control::FaultCause>(f)));
  }
  json meta = {{"kind", "cubreachd recording"},
               {"format", 1},
               {"data", kTable},
               {"mcap", kMcap},
               {"complete", complete},
               {"start_utc", start_utc_},
               {"start_monotonic_ns", start_monotonic_ns_},
               {"backend", setup_.backend},
               {"config_file", setup_.config_file.string()},
               {"period_s", setup_.period_s},
               {"every_n_cycles", every_},
               {"groups", std::move(groups)},
               {"state_names", std::move(states)},
               {"fault_causes", std::move(causes)},
               {"columns", std::move(columns)}};
  if (summary != nullptr) {
    meta["stop_utc"] = Utc(std::chrono::system_clock::now(), "%Y-%m-%dT%H:%M:%SZ");
    meta["records_written"] = summary->written;
    meta["records_dropped"] = summary->dropped;
    if (!summary->error.empty()) meta["error"] = summary->error;
  }
  return meta;
}

void DaemonRecorder::WriteMeta(bool complete, const rt::RecorderSummary* summary) const {
  files::WriteFileAtomically(dir_ / kMeta, Meta(complete, summary).dump(2) + "\n");
}

McapRecordingLayout DaemonRecorder::McapLayout() const {
  McapRecordingLayout layout;
  layout.columns = columns_;
  layout.units = units_;
  const auto column = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(columns_.begin(), columns_.end(), name) -
                                    columns_.begin());
  };
  layout.time_column = column("t_s");
  layout.new_frame_column = column("new_frame");
  for (std::size_t k = 0; k < 3; ++k) {
    layout.ball_columns[k] = column(fmt::format("ball_{}", "xyz"[k]));
  }
  if (setup_.marker_names.size() == kNumRecordedMarkers) {
    layout.marker_names = setup_.marker_names;
    for (std::size_t m = 0; m < kNumRecordedMarkers; ++m) {
      for (std::size_t k = 0; k < 3; ++k) {
        layout.marker_columns[m][k] = column(fmt::format("m{}_{}", m, "xyz"[k]));
      }
    }
  }
  for (const Channel& channel : channels_) {
    const hal::JointGroup& group = *groups_[channel.group];
    layout.joint_names.push_back(group.joint_names()[channel.joint]);
    layout.position_columns.push_back(column(fmt::format("{}_q{}", group.name(), channel.joint)));
    layout.velocity_columns.push_back(column(fmt::format("{}_qd{}", group.name(), channel.joint)));
  }
  return layout;
}

json DaemonRecorder::Start(const fs::path& requested) {
  if (recording()) {
    throw std::runtime_error(fmt::format("already recording into {}", dir_.string()));
  }
  // A name is checked before anything is made: a NUL would end it for the kernel (making the
  // folder of the part before it) and a control character would garble the log and replies.
  const std::string& asked = requested.native();
  for (std::size_t i = 0; i < asked.size(); ++i) {
    const auto byte = static_cast<unsigned char>(asked[i]);
    if (byte < 0x20 || byte == 0x7f) {
      throw std::runtime_error(fmt::format(
          "the folder '{}' holds a control character (byte {} is 0x{:02x}); a recording's "
          "folder is named in printable characters",
          config::Excerpt(asked, kMaxQuotedPathBytes), i, byte));
    }
  }
  fs::path dir = requested;
  const auto now = std::chrono::system_clock::now();
  if (dir.empty()) {
    if (setup_.dir.empty()) {
      throw std::runtime_error("no folder: give one (record start DIR) or set recording.dir");
    }
    const std::string name = Utc(now, "%Y%m%d-%H%M%S");
    dir = setup_.dir / name;
    for (int n = 2; fs::exists(dir); ++n) dir = setup_.dir / fmt::format("{}-{}", name, n);
  } else {
    // A client names a folder inside recording.dir, never elsewhere: whoever may use the socket
    // must not make the daemon's user create folders where it pleases.
    if (setup_.dir.empty()) {
      throw std::runtime_error("recording.dir is not set: a folder can only be given inside it");
    }
    const fs::path root = fs::weakly_canonical(fs::absolute(setup_.dir));
    dir = fs::weakly_canonical(fs::absolute(dir.is_relative() ? setup_.dir / dir : dir));
    const auto r = std::mismatch(root.begin(), root.end(), dir.begin(), dir.end()).first;
    if (r != root.end()) {
      throw std::runtime_error(fmt::format("'{}' is not inside recording.dir '{}'",
                                           config::Excerpt(asked, kMaxQuotedPathBytes),
                                           config::Excerpt(root.native(), kMaxQuotedPathBytes)));
    }
    if (fs::exists(dir) && !(fs::is_directory(dir) && fs::is_empty(dir))) {
      throw std::runtime_error(fmt::format("'{}' exists and is not an empty folder",
                                           config::Excerpt(dir.native(), kMaxQuotedPathBytes)));
    }
  }
  fs::create_directories(dir / fs::path(kTable).parent_path());
  dir_ = fs::absolute(dir);
  start_utc_ = Utc(now, "%Y-%m-%dT%H:%M:%SZ");
  start_monotonic_ns_ = rt::MonotonicNanos();
  WriteMeta(false, nullptr);
  session_.store(session_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  // Publishes session_ too (the loop reads it after seeing the recording start).
  recorder_->Start(dir_ / kTable, columns_, setup_.writer,
                   std::make_unique<McapRecordingSink>(dir_ / kMcap, McapLayout(), &t0_ns_));
  spdlog::info("cubreachd: recording into {}", dir_.string());
  return Status();
}

json DaemonRecorder::Stop(bool loop_running) {
  if (!recording()) throw std::runtime_error("not recording");
  const rt::RecorderSummary summary = recorder_->Stop(loop_running ? std::chrono::milliseconds(2000)
                                                                   : std::chrono::milliseconds(0));
  WriteMeta(summary.error.empty(), &summary);
  spdlog::info("cubreachd: recording into {} stopped: {} records written, {} dropped{}",
               dir_.string(), summary.written, summary.dropped,
               summary.error.empty() ? "" : "; error: " + summary.error);
  json result = {{"dir", dir_.string()},
                 {"records_written", summary.written},
                 {"records_dropped", summary.dropped},
                 {"complete", summary.error.empty()}};
  if (!summary.error.empty()) result["error"] = summary.error;
  return result;
}

json DaemonRecorder::Status() const {
  const rt::RecorderSummary s = recorder_->status();
  json status = {{"active", s.recording},
                 {"dir", dir_.empty() ? json(nullptr) : json(dir_.string())},
                 {"records_written", s.written},
                 {"records_dropped", s.dropped},
                 {"every_n_cycles", every_}};
  if (!s.error.empty()) status["error"] = s.error;
  return status;
}

json DaemonRecorder::Handle(const Request& request) {
  try {
    if (request.record_start) return OkReply(request.id, Start(request.dir));
    return OkReply(request.id, Stop());
  } catch (const std::exception& e) {
    return ErrorReply(request.id, fmt::format("record {}: {}",
                                              request.record_start ? "start" : "stop", e.what()));
  }
}

}  // namespace cubreach::daemon
