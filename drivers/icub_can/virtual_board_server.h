#pragma once

/// @file
/// Serves emulated iCub boards on CAN interfaces in front of any hal::Robot's joint groups
/// (the simulator's, the fake's): every configured board answers on its bus as the real one
/// would, drives its joints through the group's direct mode, and broadcasts what the group
/// reads back. This is what `cubreach sim --can IFACE` and `cubreach can serve-boards` run.
/// The world knows nothing of CAN; the boards know the world only through ticks.
///
/// Fault injection, from any thread or from a timed scenario: silence a board, delay every
/// frame, drop or corrupt a share of the frames, raise STATUS fault flags, report a bus-off.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "drivers/icub_can/bus_config.h"
#include "drivers/icub_can/can_backend.h"
#include "drivers/icub_can/virtual_board.h"
#include "drivers/socketcan/bus.h"
#include "hal/robot.h"

namespace cubreach::icub_can {

enum class FaultAction {
  kSilence,     ///< the board stops transmitting (value ignored)
  kUnsilence,   ///< it transmits again
  kLatency,     ///< every board frame is delayed by `value` seconds
  kDrop,        ///< a share `value` of the board frames is lost
  kCorrupt,     ///< a share `value` is damaged (truncated and scrambled: malformed at the protocol
                ///< level)
  kFaultFlags,  ///< STATUS fault flags `value` on `board`/`axis` (0 clears); the axis goes hwFault
  kCanStatus,   ///< the board's STATUS CAN-status byte (e.g. 2 = bus-off)
  kBusOff,   ///< a bus-off error frame appears on the bus (what the host's controller would report)
  kRestart,  ///< a "controller restarted" error frame
};

struct FaultEvent {
  double at_s{0.0};  ///< after the server started
  FaultAction action{FaultAction::kSilence};
  std::string interface {};  ///< "" = the first bus
  int board{1};
  int axis{0};
  double value{0.0};
};

struct FaultScenario {
  std::vector<FaultEvent> events{};
};

struct BoardServerOptions {
  double tick_s{0.001};  ///< the boards' control loop (1 ms on the DSP56F807)
  /// The server wakes this often and runs the ticks due since the last wake at once: what the
  /// host sends is answered within a wake period, broadcasts go out at the wake after their
  /// slot. 1 ms is the firmware's own rhythm; longer periods cost fewer system calls.
  double wake_period_s{0.001};
  bool step_world{true};  ///< advance a lock-step world (sim, fake) by one tick per tick
  std::uint64_t seed{1};  ///< for the drop/corrupt draws
  FaultScenario faults{};
  FirmwareIdentity identity{};  ///< what every board reports (protocol version, firmware)
};

/// Not copyable. Start/Stop/Run from one controlling thread; the injection methods and
/// stats() from any thread.
class BoardServer {
 public:
  /// Serves the boards of every bus in `buses` on the endpoint the factory opens for it,
  /// driving the groups of `world` named in the config (joint i of a configured group is joint
  /// i of the world's group of that name). Throws std::invalid_argument when a group is missing
  /// or has another number of joints.
  BoardServer(const std::vector<BusConfig>& buses, hal::Robot* world, const BusFactory& factory,
              BoardServerOptions options = {});
  ~BoardServer();
  BoardServer(const BoardServer&) = delete;
  BoardServer& operator=(const BoardServer&) = delete;

  /// Runs the boards on a thread of their own.
  void Start();
  /// Stops that thread (idempotent).
  void Stop();
  /// Runs on the calling thread until `*stop` becomes true.
  void Run(const std::atomic<bool>* stop);

  // ---- Fault injection (thread-safe). `interface` "" means the first bus. ---------------------
  void SilenceBoard(const std::string& interface, int board, bool silent);
  void SetLatency(double seconds);
  void SetDropShare(double share);
  void SetCorruptShare(double share);
  void SetFaultFlags(const std::string& interface, int board, int axis, std::uint8_t flags);
  void SetCanStatus(const std::string& interface, int board, std::uint8_t status);
  void InjectBusOff(const std::string& interface);
  void InjectRestart(const std::string& interface);

  struct Stats {
    std::uint64_t ticks{0};
    std::uint64_t late_ticks{0};     ///< ticks run late to catch up with real time
    std::uint64_t skipped_ticks{0};  ///< ticks given up (the thread was held too long)
    std::uint64_t frames_in{0};
    std::uint64_t frames_out{0};
    std::uint64_t silenced{0};
    std::uint64_t dropped{0};
    std::uint64_t corrupted{0};
    std::uint64_t delayed{0};
    std::uint64_t send_failures{0};
  };
  Stats stats() const;
  std::size_t num_buses() const { return buses_.size(); }
  /// The board at `address` of bus `bus` (read it only while the server is stopped).
  const VirtualBoard* board(std::size_t bus, int address) const;

 private:
  struct AxisBinding {
    int group{-1};  // index into groups_
    int joint{-1};
    const JointConfig* config{nullptr};
  };
  struct ServedBus;
  struct WorldGroup;
  class Sink;

  void Cycle(std::int64_t ticks, std::int64_t world_ns);
  void ApplyInjections();
  void ReceiveAll();
  void Tick();
  void TransmitAll(std::int64_t real_now);
  bool Damage(ServedBus* bus, Frame* frame);  // false: the frame is lost
  void ApplyScenario(double elapsed_s);
  void Apply(const FaultEvent& e);
  ServedBus* Find(const std::string& interface);

  std::vector<std::unique_ptr<ServedBus>> buses_;
  std::vector<std::unique_ptr<WorldGroup>> groups_;
  hal::Robot* world_;
  BoardServerOptions options_;
  std::int64_t tick_ns_;
  std::mt19937_64 rng_;
  std::atomic<std::int64_t> latency_ns_{0};
  std::atomic<double> drop_share_{0.0};
  std::atomic<double> corrupt_share_{0.0};
  std::size_t next_event_{0};
  std::int64_t start_ns_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
  bool started_{false};

  std::atomic<std::uint64_t> ticks_{0}, late_ticks_{0}, skipped_ticks_{0}, frames_in_{0},
      frames_out_{0}, silenced_{0}, dropped_{0}, corrupted_{0}, delayed_{0}, send_failures_{0};
};

/// The endpoint a board server uses on `bus.interface`: a RawSocket that receives everything
/// (no error frames, own messages off).
std::unique_ptr<socketcan::Bus> OpenBoardSocket(const BusConfig& bus);

}  // namespace cubreach::icub_can

namespace cubreach::config {
template <>
struct EnumNames<icub_can::FaultAction> {
  static constexpr std::array<std::pair<icub_can::FaultAction, std::string_view>, 9> kNames{{
      {icub_can::FaultAction::kSilence, "silence"},
      {icub_can::FaultAction::kUnsilence, "unsilence"},
      {icub_can::FaultAction::kLatency, "latency"},
      {icub_can::FaultAction::kDrop, "drop"},
      {icub_can::FaultAction::kCorrupt, "corrupt"},
      {icub_can::FaultAction::kFaultFlags, "fault_flags"},
      {icub_can::FaultAction::kCanStatus, "can_status"},
      {icub_can::FaultAction::kBusOff, "bus_off"},
      {icub_can::FaultAction::kRestart, "restart"},
  }};
};
template <>
struct Schema<icub_can::FaultEvent> {
  static void Describe(Fields<icub_can::FaultEvent>* f);
};
template <>
struct Schema<icub_can::FaultScenario> {
  static void Describe(Fields<icub_can::FaultScenario>* f);
};
}  // namespace cubreach::config
