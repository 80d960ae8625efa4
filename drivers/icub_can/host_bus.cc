#include "drivers/icub_can/host_bus.h"

#include <chrono>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "drivers/icub_can/overloaded.h"
#include "rt/clock.h"

namespace cubreach::icub_can {

namespace {

std::int64_t SecondsToNanos(double s) { return static_cast<std::int64_t>(s * 1e9); }

struct ConfigurationFrame {
  Frame frame;
  const char* what;
};

// What the open sequence, and the recovery of a board heard again, tell one joint: PID gains,
// broadcast policy, limits, current limit, velocity shift and timeout.
std::array<ConfigurationFrame, 14> ConfigurationFrames(const BusConfig& bus, const JointConfig& j) {
  const AxisAddress to{static_cast<std::uint8_t>(j.board), static_cast<std::uint8_t>(j.axis)};
  const PidGains& p = j.pid;
  const auto [lo, hi] = LimitTicks(j);
  return {{
      {Encode(SetPGain{to, p.kp}), "SET_P_GAIN"},
      {Encode(SetDGain{to, p.kd}), "SET_D_GAIN"},
      {Encode(SetIGain{to, p.ki}), "SET_I_GAIN"},
      {Encode(SetIlimGain{to, p.integral_limit}), "SET_ILIM_GAIN"},
      {Encode(SetOffset{to, p.offset}), "SET_OFFSET"},
      {Encode(SetScale{to, p.scale}), "SET_SCALE"},
      {Encode(SetTlim{to, p.output_limit}), "SET_TLIM"},
      {Encode(SetPosStictionParams{to, p.stiction_up, p.stiction_down}), "SET_POS_STICTION_PARAMS"},
      {Encode(SetBcastPolicy{to, bus.broadcast.Mask()}), "SET_BCAST_POLICY"},
      {Encode(SetMinPosition{to, lo}), "SET_MIN_POSITION"},
      {Encode(SetMaxPosition{to, hi}), "SET_MAX_POSITION"},
      {Encode(SetCurrentLimit{to, j.current_limit}), "SET_CURRENT_LIMIT"},
      {Encode(SetVelShift{to, static_cast<std::int16_t>(bus.velocity_shift)}), "SET_VEL_SHIFT"},
      {Encode(SetVelTimeout{to, static_cast<std::int16_t>(bus.velocity_timeout_ms)}),
       "SET_VEL_TIMEOUT"},
  }};
}

}  // namespace

HostBus::HostBus(const BusConfig& config, std::unique_ptr<socketcan::Bus> bus, HostBusOptions options)
    : config_(config), options_(options), raw_bus_(std::move(bus)) {
  bus_ = raw_bus_.get();
  if (!config_.record.empty()) {
    recorder_ = std::make_unique<socketcan::CandumpRecorder>(config_.record, config_.interface);
    recording_bus_ = std::make_unique<socketcan::RecordingBus>(raw_bus_.get(), recorder_.get());
    bus_ = recording_bus_.get();
  }
  for (const auto& [name, group] : config_.groups) {
    for (const JointConfig& j : group.joints) {
      joints_.push_back(&j);
      BoardState& b = boards_[j.board];
      b.configured = true;
      b.silence_window_ns = SecondsToNanos(config_.silence_periods * BroadcastPeriod(config_, j.board));
    }
  }
}

HostBus::~HostBus() {
  try {
    CloseRecording();
  } catch (...) {  // the destructor cannot report; CloseRecording() called explicitly does
  }
}

void HostBus::CloseRecording() {
  if (recorder_) recorder_->Close();
}

void HostBus::Lock() {
  while (!TryLock()) std::this_thread::sleep_for(std::chrono::microseconds(50));
}

void HostBus::Poll() {
  if (!TryLock()) {
    ++stats_.poll_skipped;
    return;
  }
  PollLocked();
  Unlock();
}

void HostBus::PollLocked() {
  bus_->Flush();
  const std::int64_t mono = rt::MonotonicNanos();
  last_poll_ns_ = mono;
  if (offset_sampled_ns_ < 0 || mono - offset_sampled_ns_ > 1'000'000'000) {
    realtime_offset_ns_ = rt::RealtimeNanos() - mono;
    offset_sampled_ns_ = mono;
  }
  const std::int64_t offset = realtime_offset_ns_;
  drained_ = false;
  for (int batch = 0; batch < 8; ++batch) {
    const std::size_t n = bus_->Receive(rx_batch_);
    for (std::size_t i = 0; i < n; ++i) {
      const Frame& f = rx_batch_[i];
      const std::int64_t stamp = f.stamp_ns != 0 ? f.stamp_ns - offset : mono;
      Handle(f, stamp < mono ? stamp : mono);
    }
    if (n < rx_batch_.size()) {
      drained_ = true;
      break;
    }
  }
}

socketcan::SendResult HostBus::Send(const Frame& frame) {
  if (!TryLock()) return socketcan::SendResult::kError;
  const socketcan::SendResult result = bus_->Send(frame);
  Unlock();
  return result;
}

socketcan::BatchResult HostBus::SendBatch(std::span<const Frame> frames) {
  if (!TryLock()) {
    socketcan::BatchResult refused;
    refused.errors = frames.size();
    return refused;
  }
  const socketcan::BatchResult result = bus_->SendBatch(frames);
  Unlock();
  return result;
}

void HostBus::NoteSilence(int address, bool silent) {
  std::int64_t& since = silent_since_ns_[address];
  if (!silent) {
    since = 0;
    BoardLink expected = BoardLink::kLost;
    links_[address].compare_exchange_strong(expected, BoardLink::kHeard, std::memory_order_acq_rel);
    return;
  }
  if (options_.passive || !drained_) return;
  if (since == 0) since = last_poll_ns_;
  if (last_poll_ns_ - since >= boards_[address].silence_window_ns) {
    links_[address].store(BoardLink::kLost, std::memory_order_release);
  }
}

void HostBus::Flush() {
  if (!TryLock()) return;  // the holder flushes as it sends
  bus_->Flush();
  Unlock();
}

void HostBus::NoteCommandCycle(bool undelivered) {
  undelivered_cycles_ = undelivered ? undelivered_cycles_ + 1 : 0;
}

void HostBus::HandlePosition(const PositionBroadcast& m, std::int64_t stamp) {
  BoardState& b = boards_[m.board];
  b.last_position_ns = stamp;
  const int slot = b.history_next;
  for (int a = 0; a < 2; ++a) {
    b.history_ticks[a][slot] = m.position_ticks[a];
    b.axis[a].position_ticks = m.position_ticks[a];
    b.axis[a].position_stamp_ns = stamp;
  }
  b.history_ns[slot] = stamp;
  b.history_next = (slot + 1) % BoardState::kHistory;
  if (b.history_count < BoardState::kHistory) ++b.history_count;
  // Velocity over the samples held (up to four periods): one tick over one 5 ms period alone
  // would be 200 ticks/s of quantisation noise.
  const int oldest = (b.history_count < BoardState::kHistory) ? 0 : b.history_next;
  const std::int64_t dt = stamp - b.history_ns[oldest];
  for (int a = 0; a < 2; ++a) {
    b.axis[a].velocity_ticks_s =
        (b.history_count >= 2 && dt > 0)
            ? static_cast<double>(m.position_ticks[a] - b.history_ticks[a][oldest]) * 1e9 /
                  static_cast<double>(dt)
            : 0.0;
  }
}

void HostBus::Handle(const Frame& frame, std::int64_t stamp) {
  if (frame.error()) return;  // the socket folded it into bus_state()
  const Decoded d = Decode(frame);
  if (!d.ok()) {
    if (d.error == DecodeError::kUnsupported || d.error == DecodeError::kNotStandard) {
      ++stats_.unsupported;
    } else {
      ++stats_.malformed;
    }
    return;
  }
  ++stats_.frames;
  auto board_of = [this](std::uint8_t address) -> BoardState* {
    BoardState& b = boards_[address];
    if (!b.configured) {
      ++stats_.foreign_boards;
      return nullptr;
    }
    return &b;
  };
  std::visit(
      Overloaded{
          [&](const PositionBroadcast& m) {
            if (board_of(m.board) != nullptr) HandlePosition(m, stamp);
          },
          [&](const StatusBroadcast& m) {
            BoardState* b = board_of(m.board);
            if (b == nullptr) return;
            for (int a = 0; a < 2; ++a) {
              b->axis[a].fault_flags = m.fault_flags[a];
              b->axis[a].mode = m.mode[a];
              b->axis[a].status_stamp_ns = stamp;
            }
            b->can_status = m.can_status;
            b->board_status = m.board_status;
            b->tx_error_count = m.tx_error_count;
            b->rx_error_count = m.rx_error_count;
          },
          [&](const PidValBroadcast& m) {
            if (BoardState* b = board_of(m.board)) {
              for (int a = 0; a < 2; ++a) b->axis[a].pid_output = m.output[a];
            }
          },
          [&](const CurrentBroadcast& m) {
            if (BoardState* b = board_of(m.board)) {
              for (int a = 0; a < 2; ++a) b->axis[a].current = m.current[a];
            }
          },
          [&](const PidErrorBroadcast& m) {
            if (BoardState* b = board_of(m.board)) {
              for (int a = 0; a < 2; ++a) b->axis[a].position_error = m.position_error[a];
            }
          },
          [&](const AdditionalStatusBroadcast& m) {
            if (BoardState* b = board_of(m.board)) {
              for (int a = 0; a < 2; ++a) b->axis[a].interaction_mode = m.interaction_mode[a];
            }
          },
          [&](const VelocityBroadcast& m) { (void)board_of(m.board); },
          [&](const OverflowBroadcast& m) {
            if (BoardState* b = board_of(m.board)) ++b->overflows;
          },
          [&](const FirmwareVersionReply& m) { OnReply(frame, Message{m}); },
          [&](const EncoderPositionReply& m) { OnReply(frame, Message{m}); },
          [&](const ControlModeReply& m) { OnReply(frame, Message{m}); },
          [&](const BootloaderReply& m) { OnReply(frame, Message{m}); },
          [&](const std::monostate&) {},
          [&](const auto&) { ++stats_.commands_seen; },
      },
      d.message);
}

void HostBus::OnReply(const Frame& frame, const Message& message) {
  ++stats_.replies;
  if (awaiting_ && frame.id == awaiting_id_ && frame.len > 0 &&
      (awaiting_any_data0_ || frame.data[0] == awaiting_data0_)) {
    matched_ = message;
    awaiting_ = false;
  }
}

hal::FaultMask HostBus::Faults(const JointConfig& joint, std::int64_t now_ns) const {
  hal::FaultMask mask = hal::kNoFault;
  const BoardState& b = boards_[joint.board];
  if (b.last_position_ns == 0 || now_ns - b.last_position_ns > b.silence_window_ns) {
    mask |= hal::kFaultSilent;
  }
  const AxisState& a = b.axis[joint.axis];
  if (a.fault_flags != 0 || a.mode == mode::kHwFault) mask |= hal::kFaultDevice;
  if (bus_->state().controller == socketcan::ControllerState::kBusOff ||
      (b.can_status & can_status::kBusOff) != 0) {
    mask |= hal::kFaultBusOff;
  }
  if (undelivered_cycles_ >= config_.communication_fault_cycles) mask |= hal::kFaultCommunication;
  return mask;
}

bool HostBus::SendBlocking(const Frame& frame, double timeout_s) {
  const socketcan::SendResult r = bus_->Send(frame);
  if (r == socketcan::SendResult::kSent) return true;
  if (r != socketcan::SendResult::kQueued) return false;
  const std::int64_t deadline = rt::MonotonicNanos() + SecondsToNanos(timeout_s);
  while (bus_->stats().tx_queue_depth > 0) {
    if (rt::MonotonicNanos() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    bus_->Flush();
  }
  return true;
}

std::optional<Message> HostBus::RequestLocked(const Frame& request, std::uint32_t reply_id,
                                              bool any_data0, double timeout_s) {
  awaiting_ = true;
  awaiting_id_ = reply_id;
  awaiting_data0_ = request.len > 0 ? request.data[0] : 0;
  awaiting_any_data0_ = any_data0;
  matched_.reset();
  const std::int64_t deadline = rt::MonotonicNanos() + SecondsToNanos(timeout_s);
  if (SendBlocking(request, timeout_s)) {
    while (!matched_) {
      PollLocked();
      if (matched_) break;
      const std::int64_t left = deadline - rt::MonotonicNanos();
      if (left <= 0) break;
      bus_->WaitReadable(left < 2'000'000 ? left : 2'000'000);
    }
  }
  awaiting_ = false;
  return matched_;
}

std::optional<Message> HostBus::Request(const Frame& request, double timeout_s) {
  Lock();
  // A board answers a polling request from its own address with data[0] unchanged.
  const std::uint32_t reply_id =
      IdClass(request.id) == kClassBootloader
          ? MakeId(kClassBootloader, IdLow(request.id), IdSource(request.id))
          : MakeId(kClassPollingMotorControl, IdLow(request.id), kHostAddress);
  std::optional<Message> reply = RequestLocked(request, reply_id, false, timeout_s);
  Unlock();
  return reply;
}

bool HostBus::WaitForMode(const JointConfig& joint, std::uint8_t mode_byte, std::int64_t since_ns,
                          std::int64_t deadline) {
  Lock();
  bool ok = false;
  while (true) {
    PollLocked();
    const AxisState& a = boards_[joint.board].axis[joint.axis];
    if (a.mode == mode_byte && a.status_stamp_ns >= since_ns) {
      ok = true;
      break;
    }
    const std::int64_t left = deadline - rt::MonotonicNanos();
    if (left <= 0) break;
    bus_->WaitReadable(left < 2'000'000 ? left : 2'000'000);
  }
  Unlock();
  return ok;
}

std::vector<int> HostBus::SilentBoards() const {
  std::vector<int> silent;
  for (int address : UsedAddresses(config_)) {
    const BoardState& b = boards_[static_cast<std::size_t>(address)];
    if (b.last_position_ns == 0 || last_poll_ns_ - b.last_position_ns > b.silence_window_ns) {
      silent.push_back(address);
    }
  }
  return silent;
}

bool HostBus::WaitForPositions(std::int64_t since_ns, double timeout_s, std::string* missing) {
  Lock();
  const std::int64_t deadline = rt::MonotonicNanos() + SecondsToNanos(timeout_s);
  bool all = false;
  while (true) {
    PollLocked();
    std::string absent;
    for (int address : UsedAddresses(config_)) {
      if (boards_[address].last_position_ns < since_ns) absent += fmt::format(" {}", address);
    }
    if (absent.empty()) {
      all = true;
      break;
    }
    if (missing != nullptr) *missing = absent;
    const std::int64_t left = deadline - rt::MonotonicNanos();
    if (left <= 0) break;
    bus_->WaitReadable(left < 2'000'000 ? left : 2'000'000);
  }
  Unlock();
  return all;
}

std::vector<int> HostBus::RestoreHeardBoards(std::string* errors) {
  std::vector<int> restored;
  for (int address : UsedAddresses(config_)) {
    BoardLink expected = BoardLink::kHeard;
    if (!links_[address].compare_exchange_strong(expected, BoardLink::kRestoring,
                                                 std::memory_order_acq_rel)) {
      continue;
    }
    bool sent = true;
    for (const JointConfig* j : joints_) {
      if (j->board != address) continue;
      for (const ConfigurationFrame& f : ConfigurationFrames(config_, *j)) {
        Lock();
        const bool ok = SendBlocking(f.frame, config_.reply_timeout_s);
        Unlock();
        if (!ok) {
          if (errors != nullptr) {
            *errors += fmt::format("{}{}: cannot send {} to board {} axis {} ({})",
                                   errors->empty() ? "" : "; ", config_.interface, f.what, j->board,
                                   j->axis, j->name);
          }
          sent = false;
          break;
        }
      }
      if (!sent) break;
    }
    // Silent again meanwhile (the control thread marked it lost): the next round takes it.
    expected = BoardLink::kRestoring;
    if (links_[address].compare_exchange_strong(expected, sent ? BoardLink::kUp : BoardLink::kLost,
                                                std::memory_order_acq_rel) &&
        sent) {
      restored.push_back(address);
    }
  }
  return restored;
}

void HostBus::Open() {
  if (options_.passive) return;
  const double t = config_.reply_timeout_s;
  auto send = [&](const Frame& f, const JointConfig& j, const char* what) {
    if (!SendBlocking(f, t)) {
      throw std::runtime_error(fmt::format(
          "{}: cannot send {} to board {} axis {} ({}): the bus does not drain (no board "
          "acknowledges on {}? {} frames queued, {} dropped)",
          config_.interface, what, j.board, j.axis, j.name, config_.interface,
          bus_->stats().tx_queue_depth, bus_->stats().tx_dropped));
    }
  };
  Lock();
  try {
    for (const JointConfig* j : joints_) {
      for (const ConfigurationFrame& f : ConfigurationFrames(config_, *j)) {
        send(f.frame, *j, f.what);
      }
    }
    for (const JointConfig* j : joints_) {
      const AxisAddress to{static_cast<std::uint8_t>(j->board), static_cast<std::uint8_t>(j->axis)};
      send(Encode(SetControlMode{to, mode::kIdle}), *j, "SET_CONTROL_MODE(idle)");
    }
    for (const JointConfig* j : joints_) {
      const AxisAddress to{static_cast<std::uint8_t>(j->board), static_cast<std::uint8_t>(j->axis)};
      const Frame request = Encode(GetFirmwareVersion{to});
      std::optional<Message> reply =
          RequestLocked(request, MakeId(kClassPollingMotorControl, to.board, kHostAddress), false, t);
      if (!reply) {
        throw std::runtime_error(fmt::format(
            "{}: board {} (axis {}, joint {}) did not answer GET_FIRMWARE_VERSION within {:.0f} ms: "
            "is it powered and on this bus? For virtual boards run `cubreach can serve-boards "
            "--iface {}` (or `cubreach sim --can {}`) with the same configuration",
            config_.interface, j->board, j->axis, j->name, t * 1e3, config_.interface,
            config_.interface));
      }
      const auto& v = std::get<FirmwareVersionReply>(*reply);
      if (v.protocol_major != kProtocolMajor || v.protocol_minor < kProtocolMinor || !v.protocol_ok) {
        throw std::runtime_error(fmt::format(
            "{}: board {} (joint {}) speaks CAN protocol {}.{}{}; cubreach needs {}.{} (firmware "
            "{}.{} build {})",
            config_.interface, j->board, j->name, v.protocol_major, v.protocol_minor,
            v.protocol_ok ? "" : " and did not acknowledge ours", kProtocolMajor, kProtocolMinor,
            v.version, v.revision, v.build));
      }
    }
  } catch (...) {
    Unlock();
    throw;
  }
  Unlock();
  const std::int64_t since = rt::MonotonicNanos();
  std::string missing;
  double wait = 0.0;
  for (int address : UsedAddresses(config_)) {
    wait = std::max(wait, 20 * BroadcastPeriod(config_, address));
  }
  if (!WaitForPositions(since, std::max(wait, t), &missing)) {
    throw std::runtime_error(fmt::format(
        "{}: board(s){} answered GET_FIRMWARE_VERSION but sent no POSITION broadcast within {:.0f} "
        "ms after SET_BCAST_POLICY 0x{:x}",
        config_.interface, missing, std::max(wait, t) * 1e3, config_.broadcast.Mask()));
  }
}

}  // namespace cubreach::icub_can
