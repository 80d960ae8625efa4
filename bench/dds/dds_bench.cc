// bench/dds/dds_bench: our DDS code path under load, for bench/dds/netns.sh (across two network
// namespaces, beside Cyclone's ddsperf on the same path) and bench/dds/loop_latency.sh (stereo
// images beside the daemon). Every endpoint is a dds::Participant / dds::Endpoint writer or
// reader of the generated ROS types (ros_types.h), written the way cubreachd writes them
// (apps/cubreachd/dds_publisher.cc: sequences pointing at our buffers, dds_write serialising),
// so the figures are those of the daemon's path, not of ddsperf's.
//
//   dds_bench pub  --type joint_states|images [--rate HZ (0: as fast as it goes)] --duration S
//                  [--batch (Cyclone's write batching)] [--burst N (samples per period; with
//                  --batch one dds_write_flush per burst)]    (prints its process's CPU time)
//   dds_bench sub  --type joint_states|images --duration S      (per-second lines + "summary:",
//                  with the process's CPU time per message received)
//   dds_bench ping --type joint_states|images [--rate HZ] --duration S   (round trips)
//   dds_bench pong --type joint_states|images --duration S
//   dds_bench size --type joint_states|images     (the CDR payload's bytes, for ddsperf's size)
//   dds_bench xml                                  (the Cyclone XML our participant uses)
// Transport options (all modes): --domain, --interface (default lo), --peer (default
// 127.0.0.1), as the daemon's `dds` section has them; multicast is always off.
// `images` is a stereo pair per period: cubreach/left/image_raw and cubreach/right/image_raw,
// --width x --height rgb8 (default 320×240); `joint_states` has --joints joints (default 16).
// Each message carries its sequence number in header.frame_id and its send time (CLOCK_REALTIME,
// one clock for every namespace of this host) in header.stamp: the subscriber counts losses and
// one-way latency from them.

#include <dds/dds.h>
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <memory>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "dds/dds_config.h"
#include "dds/participant.h"
#include "ros2/cdr.h"
#include "ros2/message_types.h"
#include "ros2/messages.h"
#include "ros_types.h"

namespace {

using cubreach::dds::Endpoint;
using cubreach::dds::Participant;
using cubreach::dds::RosQos;

/// Set by SIGTERM and SIGINT: pub, sub, ping and pong stop and print what they have (the
/// scripts end their side processes that way).
std::atomic<bool> g_stop{false};

void OnSignal(int) {
  g_stop.store(true);
}

/// The daemon's joint names on the sim backend (what its joint_states carry, 16 joints), so
/// that our messages have the daemon's size; further joints are named joint_NN.
constexpr const char* kDaemonJointNames[] = {
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
    "r_wrist_prosup",   "r_wrist_pitch",   "r_wrist_yaw",    "neck_pitch",
    "neck_roll",        "neck_yaw",        "eyes_tilt",      "eyes_version",
    "eyes_vergence",    "torso_yaw",       "torso_roll",     "torso_pitch"};

std::string JointName(int j) {
  constexpr int kNamed = static_cast<int>(std::size(kDaemonJointNames));
  return j < kNamed ? std::string(kDaemonJointNames[j]) : fmt::format("joint_{:02}", j);
}

struct Options {
  std::string type{"joint_states"};
  double rate_hz{0.0};
  double duration_s{10.0};
  double wait_match_s{10.0};
  int joints{16};
  int width{320};
  int height{240};
  bool batch{false};
  int burst{1};  // pub: samples written back to back per period
  bool flush_bursts{false};
  int latency_every{16};    // sub, joint_states: the latency of every Nth message  // pub --batch:
                            // one dds_write_flush per burst (--rate or --burst)
  std::string qos{"auto"};  // auto: the daemon's (default for joint_states, image QoS for images)
  cubreach::dds::DdsConfig dds;
};

bool IsImages(const Options& o) {
  return o.type == "images";
}

RosQos QosOf(const Options& o) {
  if (o.qos == "reliable") return cubreach::dds::kDefaultQos;
  if (o.qos == "best_effort") return cubreach::dds::kImageQos;
  return IsImages(o) ? cubreach::dds::kImageQos : cubreach::dds::kDefaultQos;
}

std::int64_t RealtimeNanos() {
  timespec t{};
  clock_gettime(CLOCK_REALTIME, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

std::int64_t MonotonicNanos() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

/// CPU seconds (user + system) of this process, every thread (Cyclone's included) so far.
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

void SleepUntil(std::int64_t monotonic_ns) {
  const timespec t{static_cast<time_t>(monotonic_ns / 1'000'000'000),
                   static_cast<long>(monotonic_ns % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
  }
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto rank =
      static_cast<std::size_t>(std::max(1.0, std::ceil(q * static_cast<double>(v.size()))));
  return v[std::min(rank, v.size()) - 1];
}

/// The messages one "sample" of a type is: one joint state, or a left and a right image. The
/// generated types' sequences point at buffers owned here (_release false), as the daemon's
/// do, so writing allocates nothing of ours.
class Messages {
 public:
  explicit Messages(const Options& o) : images_(IsImages(o)) {
    if (images_) {
      pixels_.assign(static_cast<std::size_t>(o.width) * static_cast<std::size_t>(o.height) * 3, 0);
      for (std::size_t i = 0; i < pixels_.size(); ++i) pixels_[i] = static_cast<std::uint8_t>(i);
      for (auto* image : {&left_, &right_}) {
        *image = {};
        image->header.frame_id = frame_;
        image->height = static_cast<std::uint32_t>(o.height);
        image->width = static_cast<std::uint32_t>(o.width);
        image->encoding = encoding_;
        image->step = static_cast<std::uint32_t>(o.width * 3);
        const auto n = static_cast<std::uint32_t>(pixels_.size());
        image->data = {n, n, pixels_.data(), false};
      }
    } else {
      for (int j = 0; j < o.joints; ++j) names_.push_back(JointName(j));
      for (std::string& name : names_) name_pointers_.push_back(name.data());
      position_.assign(static_cast<std::size_t>(o.joints), 0.1);
      velocity_.assign(static_cast<std::size_t>(o.joints), 0.0);
      const auto n = static_cast<std::uint32_t>(o.joints);
      joints_ = {};
      joints_.header.frame_id = frame_;
      joints_.name = {n, n, name_pointers_.data(), false};
      joints_.position = {n, n, position_.data(), false};
      joints_.velocity = {n, n, velocity_.data(), false};
      joints_.effort = {0, 0, nullptr, false};
    }
  }
  /// Stamps `seq` and now into every message of the sample; returns the stamp (CLOCK_REALTIME
  /// ns, the clock dds_write reads for the source timestamp).
  std::int64_t Stamp(std::uint64_t seq) {
    *std::to_chars(frame_, frame_ + sizeof frame_ - 1, seq).ptr = '\0';
    const std::int64_t ns = RealtimeNanos();
    const builtin_interfaces_msg_dds__Time_ stamp{static_cast<std::int32_t>(ns / 1'000'000'000),
                                                  static_cast<std::uint32_t>(ns % 1'000'000'000)};
    left_.header.stamp = right_.header.stamp = joints_.header.stamp = stamp;
    if (!images_) position_[0] = static_cast<double>(seq);
    return ns;
  }
  const void* joints() const { return &joints_; }
  const void* left() const { return &left_; }
  const void* right() const { return &right_; }

 private:
  bool images_;
  char frame_[24] = "0";
  char encoding_[8] = "rgb8";
  std::vector<std::uint8_t> pixels_;
  std::vector<std::string> names_;
  std::vector<char*> name_pointers_;
  std::vector<double> position_, velocity_;
  sensor_msgs_msg_dds__JointState_ joints_{};
  sensor_msgs_msg_dds__Image_ left_{}, right_{};
};

/// The CDR body (without the 4-byte encapsulation header) of one message of the type, as our
/// own encoder (ros2/cdr.h, checked byte-equal to Cyclone's) makes it: ddsperf's `size`.
std::size_t PayloadBytes(const Options& o) {
  if (IsImages(o)) {
    cubreach::ros2::Image image;
    image.header.frame_id = "1000000";
    image.height = static_cast<std::uint32_t>(o.height);
    image.width = static_cast<std::uint32_t>(o.width);
    image.encoding = "rgb8";
    image.step = static_cast<std::uint32_t>(o.width * 3);
    image.data.assign(static_cast<std::size_t>(o.width * o.height * 3), 0);
    return cubreach::ros2::Encode(image).size() - 4;
  }
  cubreach::ros2::JointState joints;
  joints.header.frame_id = "1000000";
  for (int j = 0; j < o.joints; ++j) joints.name.push_back(JointName(j));
  joints.position.assign(static_cast<std::size_t>(o.joints), 0.0);
  joints.velocity.assign(static_cast<std::size_t>(o.joints), 0.0);
  return cubreach::ros2::Encode(joints).size() - 4;
}

const dds_topic_descriptor_t* DescriptorOf(const Options& o) {
  return IsImages(o) ? &sensor_msgs_msg_dds__Image__desc : &sensor_msgs_msg_dds__JointState__desc;
}

std::string_view TypeHashOf(const Options& o) {
  return IsImages(o) ? cubreach::ros2::TypeOf<cubreach::ros2::Image>().type_hash
                     : cubreach::ros2::TypeOf<cubreach::ros2::JointState>().type_hash;
}

/// The topics a sample goes to: joint_states, or the two images.
std::vector<std::string> TopicsOf(const Options& o, std::string_view suffix = "") {
  if (IsImages(o)) {
    return {fmt::format("cubreach/left/image_raw{}", suffix),
            fmt::format("cubreach/right/image_raw{}", suffix)};
  }
  return {fmt::format("joint_states{}", suffix)};
}

std::vector<std::unique_ptr<Endpoint>> MakeEndpoints(const Participant& participant,
                                                     const Options& o, Endpoint::Kind kind,
                                                     const std::vector<std::string>& topics) {
  std::vector<std::unique_ptr<Endpoint>> endpoints;
  for (const std::string& topic : topics) {
    endpoints.push_back(std::make_unique<Endpoint>(participant, kind, topic, DescriptorOf(o),
                                                   TypeHashOf(o), QosOf(o)));
  }
  return endpoints;
}

/// Waits until every endpoint is matched (false after wait_match_s).
bool WaitMatched(const std::vector<std::unique_ptr<Endpoint>>& endpoints, double seconds) {
  const std::int64_t give_up = MonotonicNanos() + static_cast<std::int64_t>(seconds * 1e9);
  while (MonotonicNanos() < give_up) {
    if (std::all_of(endpoints.begin(), endpoints.end(),
                    [](const auto& e) { return e->matched() > 0; })) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

int Publish(const Options& o) {
  Participant participant(o.dds);
  // ddsperf turns Cyclone's write batching on for its whole process (ddsperf.c, main) and
  // flushes only pings: consecutive samples share RTPS messages. The daemon does not batch;
  // --batch measures what batching would give our path, beside the daemon's way.
  if (o.batch) dds_write_set_batch(true);
  const auto writers = MakeEndpoints(participant, o, Endpoint::Kind::kWriter, TopicsOf(o));
  if (!WaitMatched(writers, o.wait_match_s)) {
    fmt::print(stderr, "dds_bench pub: no subscriber matched within {} s\n", o.wait_match_s);
    return 1;
  }
  Messages messages(o);
  const std::int64_t start = MonotonicNanos();
  const double cpu_start = ProcessCpuSeconds();
  const auto end = start + static_cast<std::int64_t>(o.duration_s * 1e9);
  const std::int64_t period =
      o.rate_hz > 0 ? static_cast<std::int64_t>(std::llround(1e9 / o.rate_hz)) : 0;
  std::uint64_t seq = 0, failed = 0, bursts = 0;
  std::int64_t next = start;
  // One clock read per sample, as the daemon has (its stamp is the cycle's deadline, dds_write
  // reads the clock for the source timestamp): the stamp's, passed to dds_write_ts as that
  // source timestamp, and the end of the run checked every 64 bursts when not paced. Three
  // reads per sample (loop, stamp, dds_write) were a tenth of the writer's time on this VM's
  // kvm-clock (~34 ns a read); ddsperf's pub reads it once per 1-10 samples.
  while ((period == 0 && bursts % 64 != 0) || MonotonicNanos() < end) {
    if (g_stop.load()) break;
    if (period > 0) {
      next += period;
      SleepUntil(next);
    }
    for (int b = 0; b < o.burst; ++b) {
      const std::int64_t stamp = messages.Stamp(++seq);
      if (IsImages(o)) {
        failed += dds_write_ts(writers[0]->handle(), messages.left(), stamp) != DDS_RETCODE_OK;
        failed += dds_write_ts(writers[1]->handle(), messages.right(), stamp) != DDS_RETCODE_OK;
      } else {
        failed += dds_write_ts(writers[0]->handle(), messages.joints(), stamp) != DDS_RETCODE_OK;
      }
    }
    ++bursts;
    if (o.batch && o.flush_bursts) {
      for (const auto& w : writers) dds_write_flush(w->handle());
    }
  }
  if (o.batch) {
    for (const auto& w : writers) dds_write_flush(w->handle());
  }
  const double elapsed = static_cast<double>(MonotonicNanos() - start) * 1e-9;
  const double cpu = ProcessCpuSeconds() - cpu_start;
  const auto per_sample = static_cast<double>(writers.size());
  const double sent = static_cast<double>(seq) * per_sample;
  fmt::print(
      "pub: {} {} samples ({} messages, {} bursts of {}) in {:.2f} s = {:.0f} messages/s, {} "
      "failed writes, process cpu {:.2f} s = {:.2f} us/message{}\n",
      seq, o.type, sent, bursts, o.burst, elapsed, sent / elapsed, failed, cpu,
      sent > 0 ? cpu / sent * 1e6 : 0.0,
      o.batch ? (o.flush_bursts ? ", batched, flushed per burst" : ", batched") : "");
  std::fflush(stdout);
  // Reliable: let the readers have the last samples before the participant goes.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  return failed == 0 ? 0 : 1;
}

/// `n` zeroed samples of `descriptor`'s type (empty strings and sequences) for dds_take to
/// fill; freed with dds_sample_free(…, DDS_FREE_ALL).
std::vector<void*> SampleBuffers(const dds_topic_descriptor_t* descriptor, int n) {
  std::vector<void*> buffers;
  for (int k = 0; k < n; ++k) {
    void* buffer = dds_alloc(descriptor->m_size);
    std::memset(buffer, 0, descriptor->m_size);
    buffers.push_back(buffer);
  }
  return buffers;
}

/// Counts what a reader takes, per second, with the losses (gaps in the sequence numbers) and
/// the one-way latency (receive time minus stamp) of a sample of them.
/// Written by Cyclone's receive thread (the listener), read by the main thread: `received`
/// while running, the rest after the listener is gone.
struct ReaderStats {
  bool images{false};
  std::uint64_t latency_every{16};
  std::atomic<std::uint64_t> received{0};
  std::uint64_t lost{0}, first_seq{0}, last_seq{0};
  std::vector<double> latency_us;
  /// Samples of our own that dds_take fills, reusing their strings and sequences from one
  /// take to the next (a loan is freed, contents and all, at every return: the allocations
  /// then cost more than the rest of the reader's work, ddsperf's one-sequence type aside).
  std::vector<void*> buffers;
  const dds_topic_descriptor_t* descriptor{nullptr};
  ~ReaderStats() {
    for (void* b : buffers) dds_sample_free(b, descriptor, DDS_FREE_ALL);
  }
};

constexpr int kTakeMax = 64;
/// joint_states: one message in this many (sub --latency-every, by sequence number) has its
/// latency recorded, and only for it is the clock read: a uniform sample of the messages,
/// without a clock read per message (at several hundred thousand messages a second the reads
/// and the growing vector were a cost of ours that ddsperf's sub, which reads no clock unless
/// asked to, does not have). Images: every message.

/// One dds_take per data-available call, as ddsperf's listener does (process_data): Cyclone
/// calls the listener for every sample it delivers, so a loop until the reader is empty spent
/// a second, empty take on nearly every call. Only a full take (kTakeMax) can leave samples
/// behind, and only then is another one made.
void TakeAll(dds_entity_t reader, bool images, ReaderStats* stats) {
  void** samples = stats->buffers.data();
  dds_sample_info_t infos[kTakeMax];
  dds_return_t n;
  do {
    n = dds_take(reader, samples, infos, kTakeMax, kTakeMax);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const std_msgs_msg_dds__Header_& header =
          images ? static_cast<const sensor_msgs_msg_dds__Image_*>(samples[i])->header
                 : static_cast<const sensor_msgs_msg_dds__JointState_*>(samples[i])->header;
      std::uint64_t seq = 0;
      const char* id = header.frame_id != nullptr ? header.frame_id : "";
      std::from_chars(id, id + std::strlen(id), seq);
      if (stats->last_seq != 0 && seq > stats->last_seq + 1)
        stats->lost += seq - stats->last_seq - 1;
      if (stats->first_seq == 0) stats->first_seq = seq;
      stats->last_seq = std::max<std::uint64_t>(stats->last_seq, seq);
      stats->received.store(stats->received.load(std::memory_order_relaxed) + 1,
                            std::memory_order_relaxed);  // one writer: this thread
      if ((images || seq % stats->latency_every == 0) &&
          stats->latency_us.size() < stats->latency_us.capacity()) {
        const std::int64_t sent = static_cast<std::int64_t>(header.stamp.sec) * 1'000'000'000 +
                                  static_cast<std::int64_t>(header.stamp.nanosec);
        stats->latency_us.push_back(static_cast<double>(RealtimeNanos() - sent) * 1e-3);
      }
    }
  } while (n == kTakeMax);
}

/// Takes on Cyclone's receive thread, as `ddsperf sub` does by default (its listener mode):
/// a waitset would wake our thread for every sample, and that hand-off, not DDS, limited the
/// rate (a third of ddsperf's on loopback).
void OnDataAvailable(dds_entity_t reader, void* arg) {
  auto* stats = static_cast<ReaderStats*>(arg);
  TakeAll(reader, stats->images, stats);
}

int Subscribe(const Options& o) {
  Participant participant(o.dds);
  const auto readers = MakeEndpoints(participant, o, Endpoint::Kind::kReader, TopicsOf(o));
  std::vector<ReaderStats> stats(readers.size());
  for (std::size_t i = 0; i < readers.size(); ++i) {
    stats[i].images = IsImages(o);
    stats[i].latency_every = static_cast<std::uint64_t>(o.latency_every);
    stats[i].descriptor = DescriptorOf(o);
    stats[i].buffers = SampleBuffers(stats[i].descriptor, kTakeMax);
    stats[i].latency_us.reserve(1 << 20);  // no growing on the receive thread
    dds_listener_t* listener = dds_create_listener(&stats[i]);
    dds_lset_data_available(listener, OnDataAvailable);
    dds_set_listener(readers[i]->handle(), listener);
    dds_delete_listener(listener);
  }
  const std::size_t bytes = PayloadBytes(o);
  fmt::print("sub: {} on {}, payload {} bytes per message, QoS {}\n", o.type,
             readers[0]->topic_name(), bytes, QosOf(o).reliable ? "reliable" : "best-effort");
  std::fflush(stdout);
  // The clock starts at the first sample, so that discovery is not part of the duration.
  std::int64_t first = 0, next_report = 0;
  std::uint64_t received_at_report = 0;
  std::vector<double> per_second;  // messages in each whole second after the first
  double cpu_at_first = 0;
  const std::int64_t give_up = MonotonicNanos() + static_cast<std::int64_t>(o.wait_match_s * 1e9);
  while (true) {
    const std::int64_t now = MonotonicNanos();
    if (g_stop.load() || (first == 0 && now > give_up)) break;
    if (first != 0 && now > first + static_cast<std::int64_t>(o.duration_s * 1e9)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::uint64_t total = 0;
    for (const auto& s : stats) total += s.received.load(std::memory_order_relaxed);
    const std::int64_t t = MonotonicNanos();
    if (first == 0 && total > 0) {
      first = t;
      cpu_at_first = ProcessCpuSeconds();
      next_report = t + 1'000'000'000;
      received_at_report = total;
    }
    if (first != 0 && t >= next_report) {
      const auto delta = static_cast<double>(total - received_at_report);
      per_second.push_back(delta);
      fmt::print("{:6.1f} s  {:9.0f} messages/s  {:8.2f} MB/s\n",
                 static_cast<double>(t - first) * 1e-9, delta,
                 delta * static_cast<double>(bytes) * 1e-6);
      std::fflush(stdout);
      received_at_report = total;
      next_report += 1'000'000'000;
    }
  }
  // Every thread of this process (Cyclone's receive thread, where the listener takes, most).
  const double cpu = first != 0 ? ProcessCpuSeconds() - cpu_at_first : 0.0;
  for (const auto& reader : readers) dds_set_listener(reader->handle(), nullptr);
  std::uint64_t received = 0, lost = 0, first_seq = 0, last_seq = 0;
  std::vector<double> latency;
  for (const auto& s : stats) {
    received += s.received;
    lost += s.lost;
    first_seq = s.first_seq;
    last_seq = s.last_seq;
    latency.insert(latency.end(), s.latency_us.begin(), s.latency_us.end());
  }
  // Steady state: the whole seconds but the first (the writer starting) and the last.
  double rate = 0;
  if (per_second.size() >= 3) {
    for (std::size_t i = 1; i + 1 < per_second.size(); ++i) rate += per_second[i];
    rate /= static_cast<double>(per_second.size() - 2);
  } else if (!per_second.empty()) {
    for (double r : per_second) rate += r;
    rate /= static_cast<double>(per_second.size());
  }
  fmt::print(
      "summary: received {} lost {} seq {}..{} messages_per_s {:.1f} MB_per_s {:.3f} payload_bytes "
      "{} latency_us_p50 {:.1f} p99 {:.1f} max {:.1f} cpu_s {:.2f} cpu_us_per_message {:.2f}\n",
      received, lost, first_seq, last_seq, rate, rate * static_cast<double>(bytes) * 1e-6, bytes,
      Quantile(latency, 0.5), Quantile(latency, 0.99), Quantile(latency, 1.0), cpu,
      received > 0 ? cpu / static_cast<double>(received) * 1e6 : 0.0);
  return received > 0 ? 0 : 1;
}

/// The ping side's state, shared with the pong reader's listener (Cyclone's receive thread),
/// which times the round trip where the answer arrives, as ddsperf's ping does: no hand-off
/// to another thread inside the measured time.
struct PingState {
  bool images{false};
  std::atomic<std::uint64_t> seq{0};       // the ping in flight
  std::atomic<std::int64_t> sent_ns{0};    // when it was written (monotonic)
  std::atomic<std::uint64_t> answered{0};  // the last seq answered
  std::mutex mutex;
  std::vector<double> rtt_us;
  std::vector<void*> buffers;
  const dds_topic_descriptor_t* descriptor{nullptr};
  ~PingState() {
    for (void* b : buffers) dds_sample_free(b, descriptor, DDS_FREE_ALL);
  }
};

void OnPong(dds_entity_t reader, void* arg) {
  auto* state = static_cast<PingState*>(arg);
  dds_sample_info_t infos[8];
  dds_return_t n;
  while ((n = dds_take(reader, state->buffers.data(), infos, 8, 8)) > 0) {
    const std::int64_t now = MonotonicNanos();
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const std_msgs_msg_dds__Header_& header =
          state->images
              ? static_cast<const sensor_msgs_msg_dds__Image_*>(state->buffers[i])->header
              : static_cast<const sensor_msgs_msg_dds__JointState_*>(state->buffers[i])->header;
      const auto seq = std::strtoull(header.frame_id, nullptr, 10);
      if (seq == state->seq.load() && state->answered.load() != seq) {
        state->answered.store(seq);
        std::lock_guard<std::mutex> lock(state->mutex);
        state->rtt_us.push_back(static_cast<double>(now - state->sent_ns.load()) * 1e-3);
      }
    }
  }
}

/// Round trips: one sample out on …_ping, the same back on …_pong, the next at the next tick
/// (a ping not answered by then is a timeout).
int Ping(const Options& o) {
  Participant participant(o.dds);
  const auto writers =
      MakeEndpoints(participant, o, Endpoint::Kind::kWriter, {TopicsOf(o, "_ping").front()});
  const auto readers =
      MakeEndpoints(participant, o, Endpoint::Kind::kReader, {TopicsOf(o, "_pong").front()});
  if (!WaitMatched(writers, o.wait_match_s) || !WaitMatched(readers, o.wait_match_s)) {
    fmt::print(stderr, "dds_bench ping: no pong matched within {} s\n", o.wait_match_s);
    return 1;
  }
  PingState state;
  state.images = IsImages(o);
  state.descriptor = DescriptorOf(o);
  state.buffers = SampleBuffers(state.descriptor, 8);
  dds_listener_t* listener = dds_create_listener(&state);
  dds_lset_data_available(listener, OnPong);
  dds_set_listener(readers[0]->handle(), listener);
  dds_delete_listener(listener);
  Messages messages(o);
  std::uint64_t seq = 0;
  const std::int64_t start = MonotonicNanos();
  const auto end = start + static_cast<std::int64_t>(o.duration_s * 1e9);
  const std::int64_t period =
      static_cast<std::int64_t>(std::llround(1e9 / std::max(1.0, o.rate_hz)));
  std::int64_t next = start;
  while (MonotonicNanos() < end && !g_stop.load()) {
    next += period;
    messages.Stamp(++seq);
    state.seq.store(seq);
    state.sent_ns.store(MonotonicNanos());
    writers[0]->Write(IsImages(o) ? messages.left() : messages.joints());
    SleepUntil(next);
    next = std::max(next, MonotonicNanos() - period);  // no catching up after a stall
  }
  dds_set_listener(readers[0]->handle(), nullptr);
  std::vector<double> rtt_us;
  {
    std::lock_guard<std::mutex> lock(state.mutex);
    rtt_us = state.rtt_us;
  }
  const double mean = rtt_us.empty() ? 0.0
                                     : std::accumulate(rtt_us.begin(), rtt_us.end(), 0.0) /
                                           static_cast<double>(rtt_us.size());
  fmt::print(
      "summary: round_trips {} timeouts {} rtt_us_mean {:.1f} p50 {:.1f} p90 {:.1f} p99 {:.1f} "
      "max {:.1f} payload_bytes {}\n",
      rtt_us.size(), seq - rtt_us.size(), mean, Quantile(rtt_us, 0.5), Quantile(rtt_us, 0.9),
      Quantile(rtt_us, 0.99), Quantile(rtt_us, 1.0), PayloadBytes(o));
  return rtt_us.empty() ? 1 : 0;
}

/// The pong side: answers each ping from the ping reader's listener, on Cyclone's receive
/// thread, with the very sample taken (as ddsperf's pong does).
struct PongState {
  dds_entity_t writer{0};
  std::atomic<std::uint64_t> answered{0};
  std::vector<void*> buffers;
  const dds_topic_descriptor_t* descriptor{nullptr};
  ~PongState() {
    for (void* b : buffers) dds_sample_free(b, descriptor, DDS_FREE_ALL);
  }
};

void OnPing(dds_entity_t reader, void* arg) {
  auto* state = static_cast<PongState*>(arg);
  dds_sample_info_t infos[8];
  dds_return_t n;
  while ((n = dds_take(reader, state->buffers.data(), infos, 8, 8)) > 0) {
    for (int i = 0; i < n; ++i) {
      if (infos[i].valid_data && dds_write(state->writer, state->buffers[i]) == DDS_RETCODE_OK) {
        state->answered.fetch_add(1, std::memory_order_relaxed);
      }
    }
  }
}

int Pong(const Options& o) {
  Participant participant(o.dds);
  const auto readers =
      MakeEndpoints(participant, o, Endpoint::Kind::kReader, {TopicsOf(o, "_ping").front()});
  const auto writers =
      MakeEndpoints(participant, o, Endpoint::Kind::kWriter, {TopicsOf(o, "_pong").front()});
  PongState state;
  state.writer = writers[0]->handle();
  state.descriptor = DescriptorOf(o);
  state.buffers = SampleBuffers(state.descriptor, 8);
  dds_listener_t* listener = dds_create_listener(&state);
  dds_lset_data_available(listener, OnPing);
  dds_set_listener(readers[0]->handle(), listener);
  dds_delete_listener(listener);
  const std::int64_t end = MonotonicNanos() + static_cast<std::int64_t>(o.duration_s * 1e9);
  while (MonotonicNanos() < end && !g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  dds_set_listener(readers[0]->handle(), nullptr);
  fmt::print("pong: answered {}\n", state.answered.load());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Our DDS path (dds::Participant/Endpoint, generated ROS types) under load"};
  app.require_subcommand(1);
  Options o;
  std::string peer = "127.0.0.1";
  auto add_common = [&](CLI::App* sub) {
    sub->add_option("--type", o.type, "joint_states or images (a stereo pair per sample)")
        ->check(CLI::IsMember({"joint_states", "images"}))
        ->capture_default_str();
    sub->add_option("--domain", o.dds.domain_id, "DDS domain")->capture_default_str();
    sub->add_option("--interface", o.dds.interface, "Network interface (name or address)")
        ->capture_default_str();
    sub->add_option("--peer", peer, "Unicast discovery peer")->capture_default_str();
    sub->add_option("--joints", o.joints, "Joints per joint_states message")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    sub->add_option("--width", o.width, "Image width")->capture_default_str();
    sub->add_option("--height", o.height, "Image height")->capture_default_str();
    sub->add_option("--qos", o.qos,
                    "auto (the daemon's: reliable keep-last 10 for joint_states, best-effort "
                    "keep-last 1 for images), reliable or best_effort")
        ->check(CLI::IsMember({"auto", "reliable", "best_effort"}))
        ->capture_default_str();
    sub->add_option("-d,--duration", o.duration_s, "Seconds to run (sub: from the first sample)")
        ->capture_default_str();
    sub->add_option("--rate", o.rate_hz, "Samples per second (0: as fast as it goes)")
        ->capture_default_str();
    sub->add_option("--wait-match", o.wait_match_s, "Seconds to wait for the other side")
        ->capture_default_str();
  };
  CLI::App* pub = app.add_subcommand("pub", "Publish samples");
  pub->add_flag("--batch", o.batch,
                "Cyclone's write batching on (as ddsperf has it), flushed after each burst "
                "when --rate or --burst is set, else only when a packet is full");
  CLI::Option* burst =
      pub->add_option("--burst", o.burst,
                      "Samples written back to back per period (--rate is bursts per second)")
          ->check(CLI::Range(1, 100000))
          ->capture_default_str();
  CLI::App* sub = app.add_subcommand("sub", "Receive and count samples");
  sub->add_option("--latency-every", o.latency_every,
                  "joint_states: record the latency of every Nth message (by sequence number)")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  CLI::App* ping = app.add_subcommand("ping", "Round trips against a pong");
  CLI::App* pong = app.add_subcommand("pong", "Answer pings");
  CLI::App* size = app.add_subcommand("size", "Print one message's CDR payload bytes");
  CLI::App* xml = app.add_subcommand("xml", "Print the Cyclone XML of the transport options");
  for (CLI::App* s : {pub, sub, ping, pong, size, xml}) add_common(s);
  CLI11_PARSE(app, argc, argv);
  signal(SIGTERM, OnSignal);
  signal(SIGINT, OnSignal);
  o.flush_bursts = o.rate_hz > 0 || burst->count() > 0;
  o.dds.enabled = true;
  o.dds.allow_multicast = false;
  o.dds.peers = {peer};
  try {
    if (*pub) return Publish(o);
    if (*sub) return Subscribe(o);
    if (*ping) return Ping(o);
    if (*pong) return Pong(o);
    if (*size) {
      fmt::print("{}\n", PayloadBytes(o));
      return 0;
    }
    if (*xml) {
      fmt::print("{}\n", cubreach::dds::CycloneConfigXml(o.dds));
      return 0;
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "dds_bench: {}\n", e.what());
    return 1;
  }
  return 2;
}
