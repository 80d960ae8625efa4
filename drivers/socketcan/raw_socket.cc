#include "drivers/socketcan/raw_socket.h"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if_arp.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>

#include <fmt/format.h>

#include "drivers/socketcan/error_frame.h"
#include "rt/clock.h"

namespace cubreach::socketcan {

const char* ToString(SendResult result) {
  switch (result) {
    case SendResult::kSent: return "sent";
    case SendResult::kQueued: return "queued";
    case SendResult::kDropped: return "dropped";
    case SendResult::kError: return "error";
  }
  return "?";
}

const char* ToString(ControllerState state) {
  switch (state) {
    case ControllerState::kActive: return "error-active";
    case ControllerState::kWarning: return "error-warning";
    case ControllerState::kPassive: return "error-passive";
    case ControllerState::kBusOff: return "bus-off";
  }
  return "?";
}

const char* ToString(SocketErrorKind kind) {
  switch (kind) {
    case SocketErrorKind::kNoCanSupport: return "no SocketCAN in this kernel";
    case SocketErrorKind::kNoSuchInterface: return "no such interface";
    case SocketErrorKind::kNotCan: return "not a CAN interface";
    case SocketErrorKind::kInterfaceDown: return "interface down";
    case SocketErrorKind::kPermission: return "permission denied";
    case SocketErrorKind::kOther: return "socket error";
  }
  return "?";
}

bool PassesFilters(const Frame& frame, const std::vector<Filter>& filters) {
  if (filters.empty()) return true;
  for (const Filter& f : filters) {
    const bool match = ((frame.id ^ f.id) & f.mask) == 0;
    if (match != f.inverted) return true;
  }
  return false;
}

namespace {

constexpr const char* kHowToGetVcan =
    "On a PC whose kernel has the CAN modules: `sudo modprobe can_raw vcan` and "
    "`sudo scripts/vcan-up.sh`. On a kernel built without CAN (CONFIG_CAN not set), run the "
    "program through tests/vcan/run-in-uml.sh, which boots a user-mode Linux kernel that has vcan.";

[[noreturn]] void Fail(SocketErrorKind kind, int error_number, const std::string& message) {
  throw SocketError(kind, error_number, message);
}

std::string Errno(int e) { return fmt::format("{} (errno {})", std::strerror(e), e); }

struct Fd {
  int fd{-1};
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  int release() {
    const int out = fd;
    fd = -1;
    return out;
  }
};

void SetOption(int fd, int level, int name, const void* value, socklen_t size,
               const std::string& what, const std::string& iface) {
  if (::setsockopt(fd, level, name, value, size) != 0) {
    const int e = errno;
    Fail(e == EPERM || e == EACCES ? SocketErrorKind::kPermission : SocketErrorKind::kOther, e,
         fmt::format("CAN socket on {}: cannot set {}: {}", iface, what, Errno(e)));
  }
}


}  // namespace

struct RawSocket::Buffers {
  std::array<mmsghdr, kBatch> headers{};
  std::array<iovec, kBatch> iov{};
  std::array<can_frame, kBatch> frames{};
  std::array<std::array<char, kControlBytes>, kBatch> control{};
  // For sendmmsg.
  std::array<mmsghdr, kBatch> tx_headers{};
  std::array<iovec, kBatch> tx_iov{};
  std::array<can_frame, kBatch> tx_frames{};
};
static_assert(CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) <= 64,
              "control buffer too small");

RawSocket::RawSocket(const SocketOptions& options)
    : options_(options), tx_queue_(options.tx_queue_frames), buffers_(std::make_unique<Buffers>()) {
  const std::string& iface = options_.interface;
  if (iface.empty() || iface.size() >= IFNAMSIZ) {
    Fail(SocketErrorKind::kNoSuchInterface, EINVAL,
         fmt::format("'{}' is not a valid interface name (1 to {} characters)", iface,
                     IFNAMSIZ - 1));
  }
  Fd sock;
  sock.fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (sock.fd < 0) {
    const int e = errno;
    if (e == EAFNOSUPPORT) {
      Fail(SocketErrorKind::kNoCanSupport, e,
           fmt::format("cannot open CAN interface {}: this kernel has no SocketCAN (socket(AF_CAN) "
                       "failed: {}). {}",
                       iface, Errno(e), kHowToGetVcan));
    }
    if (e == EPROTONOSUPPORT) {
      Fail(SocketErrorKind::kNoCanSupport, e,
           fmt::format("cannot open CAN interface {}: the kernel has AF_CAN but no CAN_RAW protocol "
                       "(the can_raw module is not loaded: `sudo modprobe can_raw`): {}. {}",
                       iface, Errno(e), kHowToGetVcan));
    }
    if (e == EPERM || e == EACCES) {
      Fail(SocketErrorKind::kPermission, e,
           fmt::format("cannot open CAN interface {}: permission denied creating a raw CAN socket "
                       "({}); a security policy (seccomp, container, SELinux) forbids AF_CAN here",
                       iface, Errno(e)));
    }
    Fail(SocketErrorKind::kOther, e,
         fmt::format("cannot open CAN interface {}: socket(AF_CAN, SOCK_RAW, CAN_RAW): {}", iface,
                     Errno(e)));
  }

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, iface.c_str(), iface.size() + 1);
  if (::ioctl(sock.fd, SIOCGIFINDEX, &ifr) != 0) {
    const int e = errno;
    Fail(e == ENODEV ? SocketErrorKind::kNoSuchInterface : SocketErrorKind::kOther, e,
         fmt::format("no CAN interface '{}' ({}; `ip -br link` lists the interfaces). For a "
                     "virtual bus: `sudo scripts/vcan-up.sh {}`; for the robot's bus: "
                     "`sudo ip link set {} up type can bitrate 1000000`",
                     iface, Errno(e), iface, iface));
  }
  const int index = ifr.ifr_ifindex;
  if (::ioctl(sock.fd, SIOCGIFHWADDR, &ifr) == 0 && ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    Fail(SocketErrorKind::kNotCan, ENODEV,
         fmt::format("interface '{}' is not a CAN device (hardware type {}, expected {} = CAN)",
                     iface, ifr.ifr_hwaddr.sa_family, ARPHRD_CAN));
  }
  if (::ioctl(sock.fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP) == 0) {
    Fail(SocketErrorKind::kInterfaceDown, ENETDOWN,
         fmt::format("CAN interface '{}' is down: `sudo ip link set {} up` (a real bus also needs "
                     "`type can bitrate 1000000`)",
                     iface, iface));
  }

  // Filters: an empty list passes everything, as the kernel's default single 0/0 filter.
  if (!options_.filters.empty()) {
    std::vector<can_filter> filters;
    for (const Filter& f : options_.filters) {
      filters.push_back(can_filter{f.inverted ? (f.id | CAN_INV_FILTER) : f.id, f.mask});
    }
    SetOption(sock.fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
              static_cast<socklen_t>(filters.size() * sizeof(can_filter)), "CAN_RAW_FILTER", iface);
  }
  const can_err_mask_t error_mask = options_.error_frames ? (options_.error_mask & CAN_ERR_MASK) : 0;
  SetOption(sock.fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &error_mask, sizeof(error_mask),
            "CAN_RAW_ERR_FILTER", iface);
  const int loopback = options_.loopback ? 1 : 0;
  SetOption(sock.fd, SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof(loopback), "CAN_RAW_LOOPBACK",
            iface);
  const int own = options_.receive_own ? 1 : 0;
  SetOption(sock.fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof(own),
            "CAN_RAW_RECV_OWN_MSGS", iface);
  if (options_.timestamps) {
    const int on = 1;
    SetOption(sock.fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on), "SO_TIMESTAMPNS", iface);
  }
  const int on = 1;
  SetOption(sock.fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on), "SO_RXQ_OVFL", iface);
  if (options_.receive_buffer_bytes > 0) {
    const bool forced = options_.force_receive_buffer &&
                        ::setsockopt(sock.fd, SOL_SOCKET, SO_RCVBUFFORCE,
                                     &options_.receive_buffer_bytes, sizeof(int)) == 0;
    if (!forced) {
      SetOption(sock.fd, SOL_SOCKET, SO_RCVBUF, &options_.receive_buffer_bytes, sizeof(int),
                "SO_RCVBUF", iface);
    }
  }
  if (options_.send_buffer_bytes > 0) {
    SetOption(sock.fd, SOL_SOCKET, SO_SNDBUF, &options_.send_buffer_bytes, sizeof(int),
              "SO_SNDBUF", iface);
  }

  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = index;
  if (::bind(sock.fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const int e = errno;
    Fail(e == EPERM || e == EACCES ? SocketErrorKind::kPermission
         : e == ENODEV             ? SocketErrorKind::kNoSuchInterface
                                   : SocketErrorKind::kOther,
         e, fmt::format("cannot bind a CAN socket to '{}': {}", iface, Errno(e)));
  }

  Buffers& b = *buffers_;
  for (std::size_t i = 0; i < kBatch; ++i) {
    b.iov[i].iov_base = &b.frames[i];
    b.iov[i].iov_len = sizeof(can_frame);
    b.tx_iov[i].iov_base = &b.tx_frames[i];
    b.tx_iov[i].iov_len = sizeof(can_frame);
    b.tx_headers[i].msg_hdr.msg_iov = &b.tx_iov[i];
    b.tx_headers[i].msg_hdr.msg_iovlen = 1;
  }
  fd_ = sock.release();
}

RawSocket::~RawSocket() {
  if (fd_ >= 0) ::close(fd_);
}

RawSocket::WriteOutcome RawSocket::WriteOne(const Frame& frame) {
  can_frame cf{};
  cf.can_id = frame.id;
  cf.len = frame.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : frame.len;
  std::memcpy(cf.data, frame.data.data(), cf.len);
  const ssize_t n = ::send(fd_, &cf, sizeof(cf), MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof(cf))) {
    ++stats_.tx_frames;
    return WriteOutcome::kSent;
  }
  const int e = n < 0 ? errno : EIO;
  if (e == ENOBUFS || e == EAGAIN || e == EWOULDBLOCK || e == EINTR) return WriteOutcome::kRetryLater;
  ++stats_.tx_errors;
  return WriteOutcome::kFailed;
}

SendResult RawSocket::Defer(const Frame& frame) {
  ++stats_.tx_deferred;
  if (tx_queue_.Push(frame)) return SendResult::kQueued;
  ++stats_.tx_dropped;
  return SendResult::kDropped;
}

SendResult RawSocket::Send(const Frame& frame) {
  if (!tx_queue_.empty()) Flush();
  if (tx_queue_.empty()) {
    switch (WriteOne(frame)) {
      case WriteOutcome::kSent: return SendResult::kSent;
      case WriteOutcome::kFailed: return SendResult::kError;
      case WriteOutcome::kRetryLater: break;
    }
  }
  return Defer(frame);
}

BatchResult RawSocket::SendBatch(std::span<const Frame> frames) {
  BatchResult result;
  if (!tx_queue_.empty()) Flush();
  Buffers& b = *buffers_;
  std::size_t next = 0;
  // Frames behind a non-empty queue wait their turn, to keep the order on the bus.
  while (next < frames.size() && tx_queue_.empty()) {
    const std::size_t n = std::min(frames.size() - next, kBatch);
    for (std::size_t i = 0; i < n; ++i) {
      const Frame& f = frames[next + i];
      can_frame& cf = b.tx_frames[i];
      cf = can_frame{};
      cf.can_id = f.id;
      cf.len = f.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : f.len;
      std::memcpy(cf.data, f.data.data(), cf.len);
      b.tx_headers[i].msg_len = 0;
    }
    const int r = ::sendmmsg(fd_, b.tx_headers.data(), static_cast<unsigned>(n), MSG_DONTWAIT);
    if (r > 0) {
      next += static_cast<std::size_t>(r);
      result.sent += static_cast<std::size_t>(r);
      stats_.tx_frames += static_cast<std::uint64_t>(r);
      continue;
    }
    const int e = r < 0 ? errno : EIO;
    if (e == ENOBUFS || e == EAGAIN || e == EWOULDBLOCK || e == EINTR) break;
    ++stats_.tx_errors;  // this frame is refused for good; go on with the next
    ++result.errors;
    ++next;
  }
  for (; next < frames.size(); ++next) result.Add(Defer(frames[next]));
  return result;
}

std::size_t RawSocket::Flush() {
  std::size_t done = 0;
  while (!tx_queue_.empty()) {
    const WriteOutcome outcome = WriteOne(tx_queue_.front());
    if (outcome == WriteOutcome::kRetryLater) break;
    tx_queue_.Pop();  // sent, or refused for good (counted as an error)
    ++done;
  }
  return done;
}

std::size_t RawSocket::Receive(std::span<Frame> out) {
  Buffers& b = *buffers_;
  const std::size_t want = out.size() < kBatch ? out.size() : kBatch;
  if (want == 0) return 0;
  for (std::size_t i = 0; i < want; ++i) {
    msghdr& h = b.headers[i].msg_hdr;
    h = msghdr{};
    h.msg_iov = &b.iov[i];
    h.msg_iovlen = 1;
    h.msg_control = b.control[i].data();
    h.msg_controllen = kControlBytes;
    b.headers[i].msg_len = 0;
  }
  const int n = ::recvmmsg(fd_, b.headers.data(), static_cast<unsigned>(want), MSG_DONTWAIT, nullptr);
  if (n <= 0) return 0;
  std::size_t count = 0;
  for (int i = 0; i < n; ++i) {
    const msghdr& h = b.headers[i].msg_hdr;
    if (b.headers[i].msg_len != sizeof(can_frame)) continue;  // not a classic frame
    Frame& f = out[count];
    const can_frame& cf = b.frames[i];
    f.id = cf.can_id;
    f.len = cf.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : cf.len;
    f.data = {};
    std::memcpy(f.data.data(), cf.data, f.len);
    f.stamp_ns = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c != nullptr;
         c = CMSG_NXTHDR(const_cast<msghdr*>(&h), c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec t{};
        std::memcpy(&t, CMSG_DATA(c), sizeof(t));
        f.stamp_ns = static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t dropped = 0;
        std::memcpy(&dropped, CMSG_DATA(c), sizeof(dropped));
        // The kernel reports the socket's cumulative drop count with each frame.
        if (dropped != last_overflow_count_) {
          stats_.rx_overflow_drops += static_cast<std::uint32_t>(dropped - last_overflow_count_);
          last_overflow_count_ = dropped;
        }
      }
    }
    if (f.stamp_ns == 0) f.stamp_ns = rt::RealtimeNanos();
    CountReceived(f, &state_, &stats_);
    ++count;
  }
  return count;
}

bool RawSocket::WaitReadable(std::int64_t timeout_ns) {
  pollfd p{fd_, POLLIN, 0};
  timespec t{static_cast<time_t>(timeout_ns / 1'000'000'000), static_cast<long>(timeout_ns % 1'000'000'000)};
  const int r = ::ppoll(&p, 1, &t, nullptr);
  return r > 0 && (p.revents & POLLIN) != 0;
}

BusStats RawSocket::stats() const {
  BusStats s = stats_;
  s.tx_queue_depth = tx_queue_.size();
  s.tx_queue_high_water = tx_queue_.high_water();
  return s;
}

}  // namespace cubreach::socketcan
