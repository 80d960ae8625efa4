#include "drivers/icub_can/virtual_board_server.h"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <deque>
#include <stdexcept>

#include <fmt/format.h>

#include "drivers/socketcan/error_frame.h"
#include "drivers/socketcan/raw_socket.h"
#include "rt/clock.h"

namespace cubreach::icub_can {

struct BoardServer::ServedBus {
  BusConfig config;
  std::unique_ptr<socketcan::Bus> bus;
  std::array<std::unique_ptr<VirtualBoard>, 16> boards{};
  std::array<std::array<AxisBinding, 2>, 16> bindings{};
  std::array<std::atomic<bool>, 16> silenced{};
  std::array<std::array<std::atomic<int>, 2>, 16> pending_flags{};  // -1: nothing pending
  std::array<std::atomic<int>, 16> pending_can_status{};
  std::atomic<int> pending_bus_off{0};
  std::atomic<int> pending_restart{0};
  std::deque<std::pair<std::int64_t, Frame>> delayed;
  std::vector<Frame> outgoing;
  std::vector<Frame> batch;
  std::array<Frame, 64> rx{};
};

struct BoardServer::WorldGroup {
  hal::JointGroup* group{nullptr};
  hal::JointState state;
  std::vector<double> command;
  std::vector<bool> driven;  // joint has an active board axis this tick
  hal::ControlMode mode{hal::ControlMode::kIdle};
};

class BoardServer::Sink final : public FrameSink {
 public:
  explicit Sink(std::vector<Frame>* out) : out_(out) {}
  void Emit(const Frame& frame) override { out_->push_back(frame); }

 private:
  std::vector<Frame>* out_;
};

std::unique_ptr<socketcan::Bus> OpenBoardSocket(const BusConfig& bus) {
  socketcan::SocketOptions o;
  o.interface = bus.interface;
  o.error_frames = false;
  o.tx_queue_frames = 4096;
  o.receive_buffer_bytes = 1 << 20;
  return std::make_unique<socketcan::RawSocket>(o);
}

BoardServer::BoardServer(const std::vector<BusConfig>& buses, hal::Robot* world,
                         const BusFactory& factory, BoardServerOptions options)
    : world_(world),
      options_(std::move(options)),
      tick_ns_(static_cast<std::int64_t>(options_.tick_s * 1e9)),
      rng_(options_.seed) {
  if (tick_ns_ <= 0) throw std::invalid_argument("board server tick must be > 0");
  std::sort(options_.faults.events.begin(), options_.faults.events.end(),
            [](const FaultEvent& a, const FaultEvent& b) { return a.at_s < b.at_s; });
  for (const BusConfig& config : buses) {
    auto served = std::make_unique<ServedBus>();
    served->config = config;
    for (auto& s : served->silenced) s.store(false);
    for (auto& board : served->pending_flags) {
      for (auto& axis : board) axis.store(-1);
    }
    for (auto& s : served->pending_can_status) s.store(-1);
    for (const auto& [name, group_config] : served->config.groups) {
      hal::JointGroup* group = world->joint_group(name);
      if (group == nullptr) {
        const auto names = world->joint_group_names();
        std::string known;
        for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
        throw std::invalid_argument(fmt::format(
            "the {} world has no joint group '{}' for the boards on {} (it has: {})",
            world->backend(), name, config.interface, known.empty() ? "none" : known));
      }
      if (group->num_joints() != group_config.joints.size()) {
        throw std::invalid_argument(fmt::format(
            "group '{}' has {} joints in the {} world but {} on the boards of {}", name,
            group->num_joints(), world->backend(), group_config.joints.size(), config.interface));
      }
      auto wg = std::make_unique<WorldGroup>();
      wg->group = group;
      wg->state.Resize(group->num_joints());
      wg->command.assign(group->num_joints(), 0.0);
      wg->driven.assign(group->num_joints(), false);
      const int group_index = static_cast<int>(groups_.size());
      groups_.push_back(std::move(wg));
      for (std::size_t j = 0; j < group_config.joints.size(); ++j) {
        const JointConfig& jc = group_config.joints[j];
        served->bindings[jc.board][jc.axis] = AxisBinding{group_index, static_cast<int>(j), &jc};
      }
    }
    for (int address : UsedAddresses(served->config)) {
      BoardType type = BoardType::kMc4;
      for (const BoardConfig& b : served->config.boards) {
        if (b.address == address) type = b.type;
      }
      served->boards[address] = std::make_unique<VirtualBoard>(
          address, type,
          std::array<const JointConfig*, 2>{served->bindings[address][0].config,
                                            served->bindings[address][1].config},
          options_.identity);
    }
    served->outgoing.reserve(1024);
    served->batch.reserve(1024);
    served->bus = factory(served->config);
    buses_.push_back(std::move(served));
  }
}

BoardServer::~BoardServer() { Stop(); }

const VirtualBoard* BoardServer::board(std::size_t bus, int address) const {
  if (bus >= buses_.size() || address < 0 || address > 15) return nullptr;
  return buses_[bus]->boards[address].get();
}

BoardServer::ServedBus* BoardServer::Find(const std::string& interface) {
  if (interface.empty()) return buses_.empty() ? nullptr : buses_.front().get();
  for (auto& b : buses_) {
    if (b->config.interface == interface) return b.get();
  }
  return nullptr;
}

void BoardServer::SilenceBoard(const std::string& interface, int board, bool silent) {
  if (ServedBus* b = Find(interface); b != nullptr && board >= 0 && board < 16) {
    b->silenced[board].store(silent);
  }
}
void BoardServer::SetLatency(double seconds) {
  latency_ns_.store(static_cast<std::int64_t>(std::max(0.0, seconds) * 1e9));
}
void BoardServer::SetDropShare(double share) { drop_share_.store(std::clamp(share, 0.0, 1.0)); }
void BoardServer::SetCorruptShare(double share) { corrupt_share_.store(std::clamp(share, 0.0, 1.0)); }
void BoardServer::SetFaultFlags(const std::string& interface, int board, int axis, std::uint8_t flags) {
  if (ServedBus* b = Find(interface); b != nullptr && board >= 0 && board < 16 && (axis == 0 || axis == 1)) {
    b->pending_flags[board][axis].store(flags);
  }
}
void BoardServer::SetCanStatus(const std::string& interface, int board, std::uint8_t status) {
  if (ServedBus* b = Find(interface); b != nullptr && board >= 0 && board < 16) {
    b->pending_can_status[board].store(status);
  }
}
void BoardServer::InjectBusOff(const std::string& interface) {
  if (ServedBus* b = Find(interface)) b->pending_bus_off.fetch_add(1);
}
void BoardServer::InjectRestart(const std::string& interface) {
  if (ServedBus* b = Find(interface)) b->pending_restart.fetch_add(1);
}

BoardServer::Stats BoardServer::stats() const {
  Stats s;
  s.ticks = ticks_.load();
  s.late_ticks = late_ticks_.load();
  s.skipped_ticks = skipped_ticks_.load();
  s.frames_in = frames_in_.load();
  s.frames_out = frames_out_.load();
  s.silenced = silenced_.load();
  s.dropped = dropped_.load();
  s.corrupted = corrupted_.load();
  s.delayed = delayed_.load();
  s.send_failures = send_failures_.load();
  return s;
}

void BoardServer::Apply(const FaultEvent& e) {
  switch (e.action) {
    case FaultAction::kSilence: SilenceBoard(e.interface, e.board, true); break;
    case FaultAction::kUnsilence: SilenceBoard(e.interface, e.board, false); break;
    case FaultAction::kLatency: SetLatency(e.value); break;
    case FaultAction::kDrop: SetDropShare(e.value); break;
    case FaultAction::kCorrupt: SetCorruptShare(e.value); break;
    case FaultAction::kFaultFlags:
      SetFaultFlags(e.interface, e.board, e.axis, static_cast<std::uint8_t>(e.value));
      break;
    case FaultAction::kCanStatus:
      SetCanStatus(e.interface, e.board, static_cast<std::uint8_t>(e.value));
      break;
    case FaultAction::kBusOff: InjectBusOff(e.interface); break;
    case FaultAction::kRestart: InjectRestart(e.interface); break;
  }
}

void BoardServer::ApplyScenario(double elapsed_s) {
  while (next_event_ < options_.faults.events.size() &&
         options_.faults.events[next_event_].at_s <= elapsed_s) {
    Apply(options_.faults.events[next_event_++]);
  }
}

bool BoardServer::Damage(ServedBus* bus, Frame* f) {
  const std::uint8_t source = IdSource(f->id);
  if (!f->error() && bus->silenced[source].load(std::memory_order_relaxed)) {
    silenced_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  if (f->error()) return true;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double drop = drop_share_.load(std::memory_order_relaxed);
  if (drop > 0 && uniform(rng_) < drop) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  const double corrupt = corrupt_share_.load(std::memory_order_relaxed);
  if (corrupt > 0 && uniform(rng_) < corrupt) {
    // A damaged frame a receiver can recognise: shortened by 1..len bytes (a POSITION of 8
    // bytes arrives with fewer) and its payload scrambled. A real controller drops such a
    // frame on its CRC; here the protocol decoder must.
    std::uniform_int_distribution<int> cut(1, std::max<int>(1, f->len));
    f->len = static_cast<std::uint8_t>(f->len >= 1 ? f->len - cut(rng_) : 1);
    for (auto& byte : f->data) byte = static_cast<std::uint8_t>(byte ^ 0xA5);
    corrupted_.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

void BoardServer::TransmitAll(std::int64_t real_now) {
  const std::int64_t latency = latency_ns_.load(std::memory_order_relaxed);
  for (auto& bus : buses_) {
    bus->batch.clear();
    // Frames delayed earlier go first, to keep each board's order.
    while (!bus->delayed.empty() && bus->delayed.front().first <= real_now) {
      bus->batch.push_back(bus->delayed.front().second);
      bus->delayed.pop_front();
    }
    for (Frame f : bus->outgoing) {
      if (!Damage(bus.get(), &f)) continue;
      if (latency > 0 || !bus->delayed.empty()) {
        bus->delayed.emplace_back(real_now + latency, f);
        delayed_.fetch_add(1, std::memory_order_relaxed);
      } else {
        bus->batch.push_back(f);
      }
    }
    bus->outgoing.clear();
    if (bus->batch.empty()) continue;
    const socketcan::BatchResult r = bus->bus->SendBatch(bus->batch);
    frames_out_.fetch_add(r.sent + r.queued, std::memory_order_relaxed);
    send_failures_.fetch_add(r.dropped + r.errors, std::memory_order_relaxed);
  }
}

void BoardServer::ApplyInjections() {
  for (auto& bus : buses_) {
    for (int address = 0; address < 16; ++address) {
      VirtualBoard* b = bus->boards[address].get();
      for (int axis = 0; axis < 2; ++axis) {
        const int flags = bus->pending_flags[address][axis].exchange(-1);
        if (flags >= 0 && b != nullptr) b->SetFaultFlags(axis, static_cast<std::uint8_t>(flags));
      }
      const int status = bus->pending_can_status[address].exchange(-1);
      if (status >= 0 && b != nullptr) b->SetCanStatus(static_cast<std::uint8_t>(status));
    }
    for (int n = bus->pending_bus_off.exchange(0); n > 0; --n) {
      socketcan::ErrorFrameInfo info;
      info.classes = socketcan::error_class::kBusOff;
      bus->outgoing.push_back(socketcan::EncodeErrorFrame(info));
    }
    for (int n = bus->pending_restart.exchange(0); n > 0; --n) {
      socketcan::ErrorFrameInfo info;
      info.classes = socketcan::error_class::kRestarted;
      bus->outgoing.push_back(socketcan::EncodeErrorFrame(info));
    }
  }
}

void BoardServer::ReceiveAll() {
  for (auto& bus : buses_) {
    Sink sink(&bus->outgoing);
    bus->bus->Flush();
    while (true) {
      const std::size_t n = bus->bus->Receive(bus->rx);
      for (std::size_t i = 0; i < n; ++i) {
        if (bus->rx[i].error()) continue;
        frames_in_.fetch_add(1, std::memory_order_relaxed);
        for (auto& board : bus->boards) {
          if (board) board->Receive(bus->rx[i], &sink);
        }
      }
      if (n < bus->rx.size()) break;
    }
  }
}

void BoardServer::Tick() {
  // The world as it is now.
  for (auto& g : groups_) g->group->Read(&g->state);
  // The boards' control loops.
  for (auto& bus : buses_) {
    Sink sink(&bus->outgoing);
    for (int address = 0; address < 16; ++address) {
      VirtualBoard* b = bus->boards[address].get();
      if (b == nullptr) continue;
      std::array<std::int32_t, 2> ticks{0, 0};
      std::array<double, 2> speed{0.0, 0.0};
      for (int axis = 0; axis < 2; ++axis) {
        const AxisBinding& bind = bus->bindings[address][axis];
        if (bind.config == nullptr) continue;
        const WorldGroup& g = *groups_[bind.group];
        ticks[axis] = RadiansToTicks(g.state.position[bind.joint], *bind.config);
        speed[axis] = RadPerSecondToTicksPerSecond(g.state.velocity[bind.joint], *bind.config);
      }
      b->Tick(ticks, speed, &sink);
      for (int axis = 0; axis < 2; ++axis) {
        const AxisBinding& bind = bus->bindings[address][axis];
        if (bind.config == nullptr) continue;
        WorldGroup& g = *groups_[bind.group];
        g.driven[bind.joint] = b->active(axis);
        g.command[bind.joint] = TicksToRadians(b->desired(axis), *bind.config);
      }
    }
  }
  // Drive the world: direct mode while any axis of a group is powered, idle otherwise.
  // A group has one mode, so its unpowered joints are told to stay where they are.
  for (auto& g : groups_) {
    const bool any = std::any_of(g->driven.begin(), g->driven.end(), [](bool d) { return d; });
    const hal::ControlMode want = any ? hal::ControlMode::kDirect : hal::ControlMode::kIdle;
    if (want != g->mode) {
      if (want == hal::ControlMode::kDirect) {
        g->group->Enable();
        g->group->SetControlMode(hal::ControlMode::kDirect);
      } else {
        g->group->SetControlMode(hal::ControlMode::kIdle);
      }
      g->mode = want;
    }
    if (any) {
      for (std::size_t j = 0; j < g->command.size(); ++j) {
        if (!g->driven[j]) g->command[j] = g->state.position[j];
      }
      g->group->WritePositions(g->command);
    }
  }
  if (options_.step_world) world_->Step(tick_ns_);
  ticks_.fetch_add(1, std::memory_order_relaxed);
}

void BoardServer::Cycle(std::int64_t ticks, std::int64_t world_ns) {
  ApplyInjections();
  ReceiveAll();
  for (std::int64_t k = 0; k < ticks; ++k) {
    ApplyScenario(static_cast<double>(world_ns + k * tick_ns_) * 1e-9);
    Tick();
  }
  TransmitAll(rt::MonotonicNanos());
}

void BoardServer::Run(const std::atomic<bool>* stop) {
  start_ns_ = rt::MonotonicNanos();
  next_event_ = 0;
  // The boards' time advances in 1 ms ticks, run in batches of one wake period: each wake
  // receives what the host sent, runs the ticks due since the last wake (more when the
  // thread was held up, up to 100 ms of them), and sends what the boards produced. Few
  // system calls per wake matter where they are expensive (user-mode Linux: ~0.2 ms each).
  const std::int64_t wake_ns = std::max(tick_ns_, static_cast<std::int64_t>(options_.wake_period_s * 1e9));
  const std::int64_t max_ticks = std::max<std::int64_t>(100'000'000 / tick_ns_, wake_ns / tick_ns_);
  std::int64_t done = 0;  // ticks run since start
  std::int64_t next = start_ns_;
  while (!stop->load(std::memory_order_acquire)) {
    next += wake_ns;
    const timespec wake = rt::ToTimespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
    }
    const std::int64_t now = rt::MonotonicNanos();
    std::int64_t due = (now - start_ns_) / tick_ns_ - done;
    if (due > max_ticks) {
      skipped_ticks_.fetch_add(static_cast<std::uint64_t>(due - max_ticks), std::memory_order_relaxed);
      done += due - max_ticks;
      due = max_ticks;
    }
    if (due > wake_ns / tick_ns_) {
      late_ticks_.fetch_add(static_cast<std::uint64_t>(due - wake_ns / tick_ns_), std::memory_order_relaxed);
    }
    if (now > next + wake_ns) next = now - (now - start_ns_) % wake_ns;  // re-phase after a stall
    Cycle(due, done * tick_ns_);
    done += due;
  }
}

void BoardServer::Start() {
  if (started_) return;
  started_ = true;
  stop_.store(false);
  thread_ = std::thread([this] { Run(&stop_); });
}

void BoardServer::Stop() {
  stop_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
  started_ = false;
}

}  // namespace cubreach::icub_can

namespace cubreach::config {
using icub_can::FaultEvent;
using icub_can::FaultScenario;

void Schema<FaultEvent>::Describe(Fields<FaultEvent>* f) {
  f->Add("at_s", &FaultEvent::at_s, "When, after the boards started [s]", Range{0.0, 1e6});
  f->Add("action", &FaultEvent::action, "What happens", Required{});
  f->Add("interface", &FaultEvent::interface, "Which bus (empty: the first)");
  f->Add("board", &FaultEvent::board, "Board address", Range{1, 14});
  f->Add("axis", &FaultEvent::axis, "Axis (fault_flags)", Range{0, 1});
  f->Add("value", &FaultEvent::value,
         "latency [s], drop/corrupt share, fault_flags / can_status bits", Range{0.0, 255.0});
  f->Validate([](const FaultEvent& e) -> std::optional<Problem> {
    if ((e.action == icub_can::FaultAction::kDrop || e.action == icub_can::FaultAction::kCorrupt) &&
        e.value > 1.0) {
      return Problem{"value", fmt::format("expected a share in [0, 1], got {}", e.value)};
    }
    return std::nullopt;
  });
}

void Schema<FaultScenario>::Describe(Fields<FaultScenario>* f) {
  f->Add("events", &FaultScenario::events, "Faults to inject, in time order");
}
}  // namespace cubreach::config
