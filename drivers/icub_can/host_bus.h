#pragma once

/// @file
/// The host side of one CAN bus of iCub boards: drains the socket without blocking, decodes
/// the broadcasts into per-axis state, detects faults (silent boards, STATUS fault flags,
/// bus-off), sends commands, and — outside the control loop only — runs the reference driver's
/// open sequence and waits for replies and mode confirmations.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivers/icub_can/bus_config.h"
#include "drivers/icub_can/codec.h"
#include "drivers/socketcan/bus.h"
#include "drivers/socketcan/recorder.h"
#include "hal/types.h"

namespace cubreach::icub_can {

/// What the broadcasts said about one axis.
struct AxisState {
  std::int32_t position_ticks{0};
  double velocity_ticks_s{0};
  std::int64_t position_stamp_ns{0};  ///< CLOCK_MONOTONIC of the newest POSITION, 0 = none yet
  std::uint8_t fault_flags{0};        ///< from STATUS
  std::uint8_t mode{mode::kNotConfigured};  ///< from STATUS
  std::int64_t status_stamp_ns{0};
  std::int16_t pid_output{0};
  std::int16_t current{0};
  std::int16_t position_error{0};
  std::uint8_t interaction_mode{0};
};

/// What the broadcasts said about one board address.
struct BoardState {
  bool configured{false};  ///< carries a configured joint
  std::int64_t silence_window_ns{0};
  std::int64_t last_position_ns{0};
  std::uint8_t can_status{0};
  std::uint8_t board_status{0};
  std::uint8_t tx_error_count{0};
  std::uint8_t rx_error_count{0};
  std::uint64_t overflows{0};  ///< OVERFLOW broadcasts ("CAN packet loss, board buffer full")
  std::array<AxisState, 2> axis{};
  // Last few POSITION samples per axis, for the velocity estimate.
  static constexpr int kHistory = 5;
  std::array<std::array<std::int32_t, kHistory>, 2> history_ticks{};
  std::array<std::int64_t, kHistory> history_ns{};
  int history_count{0};
  int history_next{0};
};

/// Counters of the protocol layer (the socket's are in socketcan::BusStats).
struct HostStats {
  std::uint64_t frames{0};       ///< data frames decoded
  std::uint64_t malformed{0};    ///< wrong length, impossible address or field: counted and dropped
  std::uint64_t unsupported{0};  ///< well-formed traffic we do not use
  std::uint64_t foreign_boards{0};  ///< broadcasts from an address not in the config
  std::uint64_t replies{0};
  std::uint64_t commands_seen{0};  ///< other hosts' commands (or a replayed log's)
  std::uint64_t poll_skipped{0};   ///< RT polls skipped because a non-RT request held the bus
};

/// Whether a board takes part: the control thread marks it lost when it falls silent and heard
/// when it speaks again; the recovery (outside the loop) configures it again and marks it up.
enum class BoardLink : std::uint8_t {
  kUp,         ///< configured and heard
  kLost,       ///< silent since it was configured
  kHeard,      ///< speaks again, not configured again yet
  kRestoring,  ///< being configured again (RestoreHeardBoards)
};

struct HostBusOptions {
  bool passive{false};  ///< replay: no open sequence, no waiting for boards
};

/// Not copyable. Poll/Send/Faults are real-time safe and called from the control thread; Open,
/// Request, WaitForMode and SendBlocking block and are called while the loop is not commanding
/// (they exclude the control thread with a flag it only tries, never waits on).
class HostBus {
 public:
  /// Takes the endpoint (RawSocket on the robot). When config.record is set, the traffic is
  /// recorded there.
  HostBus(const BusConfig& config, std::unique_ptr<socketcan::Bus> bus,
          HostBusOptions options = {});
  ~HostBus();
  HostBus(const HostBus&) = delete;
  HostBus& operator=(const HostBus&) = delete;

  // ---- Control thread. -----------------------------------------------------------------------
  /// Receives everything pending (up to 512 frames) and updates the state.
  void Poll();
  socketcan::SendResult Send(const Frame& frame);
  /// Several frames with one system call.
  socketcan::BatchResult SendBatch(std::span<const Frame> frames);
  /// CLOCK_MONOTONIC of the last Poll (saves a clock read per cycle).
  std::int64_t last_poll_ns() const { return last_poll_ns_; }
  /// The joint's fault bits now (silent, device, bus-off, communication).
  hal::FaultMask Faults(const JointConfig& joint, std::int64_t now_ns) const;
  const AxisState& axis(const JointConfig& joint) const {
    return boards_[joint.board].axis[joint.axis];
  }
  const BoardState& board(int address) const { return boards_[address]; }
  /// What a read found of the board at `address`: silent, it is marked lost (kept so, whatever
  /// it says, until it is configured again) once it is still silent at a poll its silence
  /// window later and the socket was drained — not on the backlog a read finds after a pause
  /// (the kernel keeps the oldest frames when a socket's buffer is full, so the first read
  /// after one looks silent). Heard after kLost, it is marked heard. Nothing on a passive bus
  /// (a log plays what it plays).
  void NoteSilence(int address, bool silent);
  BoardLink link(int address) const { return links_[address].load(std::memory_order_acquire); }
  /// Flushes the TX queue unless a non-real-time call holds the bus.
  void Flush();
  /// Counts a command cycle in which some frame was not delivered at once (queued, dropped,
  /// refused); `undelivered = false` resets the run.
  void NoteCommandCycle(bool undelivered);

  // ---- Outside the control loop. ---------------------------------------------------------------
  /// The reference driver's open sequence for every configured joint: PID gains, broadcast
  /// policy, limits, current limit, velocity shift and timeout, control mode idle, then
  /// GET_FIRMWARE_VERSION (protocol 1.6 required) and a first POSITION broadcast from every
  /// board. Throws std::runtime_error naming the board, joint and interface on failure.
  void Open();
  /// Configures every board heard again after a silence (BoardLink::kHeard) as Open did — gains,
  /// broadcast policy, limits, current limit, velocity shift and timeout — and marks it up. Not
  /// its control mode: a board that was only cut off holds its joints, and idling it would drop
  /// them; one that restarted is idle anyway. Not the firmware check either: its replies would
  /// need the bus's state, which the control thread reads while this runs. Holds the bus one
  /// frame at a time, so the control thread's polls and commands go on between them (a few are
  /// refused: kBusy). Returns the boards restored, with what failed in `errors`.
  std::vector<int> RestoreHeardBoards(std::string* errors);
  /// Sends and keeps flushing until the kernel took the frame (or `timeout_s` passed).
  bool SendBlocking(const Frame& frame, double timeout_s);
  /// Sends `request` and waits for the reply with the same opcode and axis from that board.
  std::optional<Message> Request(const Frame& request, double timeout_s);
  /// Waits until a STATUS received after `since_ns` (monotonic) reports `mode_byte` for the
  /// axis (true), or until `deadline_ns`.
  bool WaitForMode(const JointConfig& joint, std::uint8_t mode_byte, std::int64_t since_ns,
                   std::int64_t deadline_ns);
  /// The configured boards (addresses) whose last POSITION broadcast is older than their
  /// silence window at the last Poll, or that sent none.
  std::vector<int> SilentBoards() const;
  /// Waits until every configured board has sent POSITION after `since_ns` (monotonic).
  bool WaitForPositions(std::int64_t since_ns, double timeout_s, std::string* missing);

  const BusConfig& config() const { return config_; }
  const std::vector<const JointConfig*>& joints() const { return joints_; }
  socketcan::Bus& bus() { return *bus_; }
  socketcan::BusStats bus_stats() const { return bus_->stats(); }
  socketcan::BusState bus_state() const { return bus_->state(); }
  const HostStats& stats() const { return stats_; }
  bool passive() const { return options_.passive; }
  /// The recorder, when config.record is set (for its counters).
  const socketcan::CandumpRecorder* recorder() const { return recorder_.get(); }
  /// Stops recording and renames the log into place (also done by the destructor).
  void CloseRecording();

 private:
  void Handle(const Frame& frame, std::int64_t stamp_mono_ns);
  void HandlePosition(const PositionBroadcast& m, std::int64_t stamp);
  void PollLocked();
  void OnReply(const Frame& frame, const Message& message);
  std::optional<Message> RequestLocked(const Frame& request, std::uint32_t reply_id, bool any_data0,
                                       double timeout_s);
  bool TryLock() { return !busy_.exchange(true, std::memory_order_acquire); }
  void Lock();
  void Unlock() { busy_.store(false, std::memory_order_release); }

  BusConfig config_;
  HostBusOptions options_;
  std::unique_ptr<socketcan::Bus> raw_bus_;
  std::unique_ptr<socketcan::CandumpRecorder> recorder_;
  std::unique_ptr<socketcan::RecordingBus> recording_bus_;
  socketcan::Bus* bus_{nullptr};
  std::vector<const JointConfig*> joints_;
  std::array<BoardState, 16> boards_{};
  std::array<Frame, 64> rx_batch_{};
  HostStats stats_{};
  int undelivered_cycles_{0};
  std::int64_t last_poll_ns_{0};
  bool drained_{true};  // the last poll read everything pending (not a backlog's oldest part)
  std::array<std::int64_t, 16> silent_since_ns_{};  // the poll that first found it silent
  std::int64_t realtime_offset_ns_{0};  // CLOCK_REALTIME − CLOCK_MONOTONIC
  std::int64_t offset_sampled_ns_{-1};  // refreshed once a second: clock reads cost a
                                        // system call each on some kernels (user-mode Linux)
  // The reply a non-real-time Request waits for (touched only while holding busy_).
  bool awaiting_{false};
  bool awaiting_any_data0_{false};
  std::uint32_t awaiting_id_{0};
  std::uint8_t awaiting_data0_{0};
  std::optional<Message> matched_;
  std::atomic<bool> busy_{false};
  std::array<std::atomic<BoardLink>, 16> links_{};  // value-initialised: kUp
};

}  // namespace cubreach::icub_can
