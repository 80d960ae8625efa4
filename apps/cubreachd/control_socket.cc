#include "apps/cubreachd/control_socket.h"

#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <pthread.h>
#include <pwd.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace cubreach::daemon {

namespace {

[[noreturn]] void ThrowErrno(const std::string& what) {
  throw std::system_error(errno, std::generic_category(), what);
}

sockaddr_un MakeAddress(const std::filesystem::path& path) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  const std::string text = path.string();
  if (text.size() >= sizeof(address.sun_path)) {
    throw std::invalid_argument(fmt::format("socket path '{}' is longer than {} bytes", text,
                                            sizeof(address.sun_path) - 1));
  }
  std::memcpy(address.sun_path, text.c_str(), text.size() + 1);
  return address;
}

std::string Dump(const nlohmann::json& reply) {
  return reply.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

// Writes all of `data` to a non-blocking socket, waiting at most `timeout_ms` in total.
bool WriteAll(int fd, std::string_view data, int timeout_ms) {
  while (!data.empty()) {
    const ssize_t n = ::send(fd, data.data(), data.size(), MSG_NOSIGNAL);
    if (n > 0) {
      data.remove_prefix(static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      pollfd p{fd, POLLOUT, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) return false;
      continue;
    }
    return false;
  }
  return true;
}

struct Client {
  int fd{-1};
  std::string buffer;
  bool closing{false};
  bool reserved{false};         ///< beyond max_clients: hold, idle or shutdown only
  std::int64_t deadline_ns{0};  ///< closed when this passes without a whole request
};

std::int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t SecondsToNs(double s) {
  return static_cast<std::int64_t>(s * 1e9);
}

bool MayUseAReservedConnection(Command command) {
  return command == Command::kHold || command == Command::kIdle || command == Command::kShutdown;
}

}  // namespace

PeerPolicy::PeerPolicy(const std::string& group) : own_uid_(::geteuid()), group_name_(group) {
  if (group.empty()) return;
  std::vector<char> buffer(16384);
  struct group entry{};
  struct group* result = nullptr;
  int error = 0;
  while ((error = ::getgrnam_r(group.c_str(), &entry, buffer.data(), buffer.size(), &result)) == ERANGE) {
    buffer.resize(buffer.size() * 4);
  }
  if (error != 0 || result == nullptr) {
    throw std::invalid_argument(fmt::format("control socket group '{}' does not exist", group));
  }
  has_group_ = true;
  group_id_ = entry.gr_gid;
}

bool PeerPolicy::Allows(uid_t uid, gid_t gid, std::string* why) const {
  if (uid == 0 || uid == own_uid_) return true;
  if (has_group_) {
    if (gid == group_id_) return true;
    // Supplementary groups are not in SO_PEERCRED: look the user up.
    std::vector<char> buffer(16384);
    struct passwd entry{};
    struct passwd* result = nullptr;
    if (::getpwuid_r(uid, &entry, buffer.data(), buffer.size(), &result) == 0 && result != nullptr) {
      int count = 64;
      std::vector<gid_t> groups(static_cast<std::size_t>(count));
      if (::getgrouplist(entry.pw_name, entry.pw_gid, groups.data(), &count) < 0) {
        groups.resize(static_cast<std::size_t>(count));
        ::getgrouplist(entry.pw_name, entry.pw_gid, groups.data(), &count);
      }
      for (int i = 0; i < count; ++i) {
        if (groups[static_cast<std::size_t>(i)] == group_id_) return true;
      }
    }
  }
  if (why != nullptr) {
    *why = has_group_ ? fmt::format("uid {} is neither the daemon's user ({}) nor in group '{}'", uid,
                                    own_uid_, group_name_)
                      : fmt::format("uid {} is not the daemon's user ({})", uid, own_uid_);
  }
  return false;
}

ControlSocket::ControlSocket(const ControlSocketOptions& options, Handler handler)
    : options_(options), handler_(std::move(handler)), policy_(options.group) {
  (void)MakeAddress(options_.path);  // refuses a path too long for a Unix socket
  std::error_code ignored;
  std::filesystem::create_directories(options_.path.parent_path(), ignored);
  // A socket file left by a previous run that nobody listens on any more is removed.
  struct stat st{};
  if (::lstat(options_.path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      throw std::runtime_error(fmt::format("'{}' exists and is not a socket", options_.path.string()));
    }
    try {
      (void)SendRequest(options_.path, R"({"command":"status"})", 200);
      throw std::runtime_error(
          fmt::format("another daemon is listening on '{}'", options_.path.string()));
    } catch (const std::system_error&) {
      ::unlink(options_.path.c_str());
    }
  }
  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) ThrowErrno("cannot create the control socket");
  // Bound under a temporary name without group/other access, given its group and mode, put
  // to listening, and only then renamed into place: a client finds either no socket or the
  // finished one, never one with the wrong mode or not yet listening.
  const std::filesystem::path staging = options_.path.string() + fmt::format(".{}.tmp", ::getpid());
  const sockaddr_un staging_address = MakeAddress(staging);
  ::unlink(staging.c_str());
  const mode_t previous = ::umask(0177);
  const int bound =
      ::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&staging_address), sizeof(staging_address));
  ::umask(previous);
  if (bound != 0) ThrowErrno(fmt::format("cannot bind the control socket '{}'", staging.string()));
  auto fail = [&](const std::string& what) {
    const int error = errno;
    ::unlink(staging.c_str());
    errno = error;
    ThrowErrno(what);
  };
  if (policy_.has_group() && ::chown(staging.c_str(), static_cast<uid_t>(-1), policy_.group_id()) != 0) {
    fail(fmt::format("cannot give '{}' to group '{}'", options_.path.string(), options_.group));
  }
  if (::chmod(staging.c_str(), options_.mode) != 0) {
    fail(fmt::format("cannot set the mode of '{}'", options_.path.string()));
  }
  if (::listen(listen_fd_, 16) != 0) fail("cannot listen on the control socket");
  if (::rename(staging.c_str(), options_.path.c_str()) != 0) {
    fail(fmt::format("cannot put the control socket at '{}'", options_.path.string()));
  }
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) ThrowErrno("eventfd");
}

ControlSocket::~ControlSocket() {
  Stop();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  if (wake_fd_ >= 0) ::close(wake_fd_);
  ::unlink(options_.path.c_str());
}

void ControlSocket::Start() {
  if (!thread_.joinable()) {
    thread_ = std::thread([this] {
      pthread_setname_np(pthread_self(), "cubreachd-ctl");  // for top -H, ps -L
      Serve();
    });
  }
}

void ControlSocket::Stop() {
  if (!thread_.joinable()) return;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof(one));
  thread_.join();
}

void ControlSocket::Serve() {
  std::vector<Client> clients;
  std::vector<pollfd> fds;
  const std::int64_t idle_ns = SecondsToNs(options_.idle_timeout_s);
  const std::int64_t request_ns = SecondsToNs(options_.request_timeout_s);
  const std::int64_t reserved_ns = SecondsToNs(options_.reserved_timeout_s);
  while (true) {
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    std::int64_t next_deadline = INT64_MAX;
    for (const Client& c : clients) {
      fds.push_back({c.fd, POLLIN, 0});
      next_deadline = std::min(next_deadline, c.deadline_ns);
    }
    int timeout_ms = -1;
    if (next_deadline != INT64_MAX) {
      timeout_ms = static_cast<int>(
          std::clamp<std::int64_t>((next_deadline - NowNs()) / 1'000'000 + 1, 0, 60'000));
    }
    if (::poll(fds.data(), fds.size(), timeout_ms) < 0) {
      if (errno == EINTR) continue;
      spdlog::error("control socket: poll failed: {}", std::strerror(errno));
      break;
    }
    if (fds[0].revents != 0) break;  // Stop()
    // Clients accepted below are polled from the next round on: fds has none of their events.
    const std::size_t polled = fds.size() - 2;

    if (fds[1].revents & POLLIN) {
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
      if (fd >= 0) {
        ucred cred{};
        socklen_t length = sizeof(cred);
        std::string why;
        if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &length) != 0) {
          why = "credentials unavailable";
        }
        const auto reserved_in_use = std::count_if(clients.begin(), clients.end(),
                                                   [](const Client& c) { return c.reserved; });
        const bool full =
            static_cast<int>(clients.size() - static_cast<std::size_t>(reserved_in_use)) >=
            options_.max_clients;
        if (!why.empty() || !policy_.Allows(cred.uid, cred.gid, &why)) {
          ++refused_;
          spdlog::warn("control socket: refused pid {} uid {}: {}", cred.pid, cred.uid, why);
          WriteAll(fd, Dump(ErrorReply(0, "permission denied: " + why)), 100);
          ::close(fd);
        } else if (full && reserved_in_use >= kReservedConnections) {
          WriteAll(fd, Dump(ErrorReply(0, "too many clients")), 100);
          ::close(fd);
        } else if (full) {
          // The operator's way in when every slot is taken: one hold, idle or shutdown.
          clients.push_back({fd, {}, false, true, NowNs() + reserved_ns});
        } else {
          clients.push_back({fd, {}, false, false, NowNs() + idle_ns});
        }
      }
    }

    for (std::size_t i = 0; i < polled; ++i) {
      const short revents = fds[i + 2].revents;
      Client& client = clients[i];
      if (revents == 0) continue;
      char chunk[4096];
      const ssize_t n = ::recv(client.fd, chunk, sizeof(chunk), 0);
      if (n <= 0) {
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
        client.closing = true;
        continue;
      }
      const bool was_idle = client.buffer.empty();
      client.buffer.append(chunk, static_cast<std::size_t>(n));
      // A request begun must end within request_timeout_s (a reserved connection keeps its
      // shorter deadline).
      if (was_idle && !client.reserved) client.deadline_ns = NowNs() + request_ns;
      std::size_t newline;
      while (!client.closing && (newline = client.buffer.find('\n')) != std::string::npos) {
        const std::string line = client.buffer.substr(0, newline);
        client.buffer.erase(0, newline + 1);
        nlohmann::json reply;
        std::visit(
            [&](auto&& parsed) {
              using T = std::decay_t<decltype(parsed)>;
              if constexpr (std::is_same_v<T, ProtocolError>) {
                ++bad_requests_;
                reply = ErrorReply(parsed.id, parsed.message);
              } else if (client.reserved && !MayUseAReservedConnection(parsed.command)) {
                ++bad_requests_;
                reply = ErrorReply(parsed.id,
                                   fmt::format("too many clients: {} connections are open, and "
                                               "beyond them only hold, idle and shutdown are "
                                               "served",
                                               options_.max_clients));
              } else {
                ++requests_;
                try {
                  reply = handler_(parsed);
                } catch (const std::exception& e) {
                  reply = ErrorReply(parsed.id, e.what());
                }
              }
            },
            ParseRequest(line));
        if (!WriteAll(client.fd, Dump(reply), 1000)) client.closing = true;
        if (client.reserved) client.closing = true;  // one request only
      }
      if (!client.reserved) {
        client.deadline_ns = NowNs() + (client.buffer.empty() ? idle_ns : request_ns);
      }
      if (client.buffer.size() > kMaxRequestBytes) {
        ++bad_requests_;
        WriteAll(client.fd,
                 Dump(ErrorReply(0, fmt::format("request exceeds {} bytes", kMaxRequestBytes))), 100);
        client.closing = true;
      }
    }
    const std::int64_t now = NowNs();
    for (Client& client : clients) {
      if (client.closing || now < client.deadline_ns) continue;
      ++dropped_;
      const char* why = client.reserved         ? "no hold, idle or shutdown in time"
                        : client.buffer.empty() ? "idle for too long"
                                                : "a request that did not end in time";
      WriteAll(client.fd, Dump(ErrorReply(0, fmt::format("closed: {}", why))), 100);
      client.closing = true;
    }
    for (std::size_t i = clients.size(); i-- > 0;) {
      if (clients[i].closing) {
        ::close(clients[i].fd);
        clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(i));
      }
    }
  }
  for (Client& c : clients) ::close(c.fd);
}

std::string SendRequest(const std::filesystem::path& socket_path, const std::string& line,
                        int timeout_ms) {
  const sockaddr_un address = MakeAddress(socket_path);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) ThrowErrno("cannot create a socket");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    ThrowErrno(fmt::format("cannot reach cubreachd at '{}' (is it running? is the path in its "
                           "config's control.socket?)",
                           socket_path.string()));
  }
  timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
  const std::string request = line + "\n";
  // A refused peer is answered and closed before the daemon reads anything: the send may then
  // fail (EPIPE) with the refusal already waiting to be read.
  if (!WriteAll(fd, request, timeout_ms) && errno != EPIPE && errno != ECONNRESET) {
    ThrowErrno("cannot send the request");
  }
  std::string reply;
  char chunk[4096];
  while (reply.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(fd, chunk, sizeof(chunk), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) ThrowErrno("no reply from cubreachd");
    if (n == 0) break;
    reply.append(chunk, static_cast<std::size_t>(n));
  }
  if (reply.empty()) throw std::system_error(ECONNRESET, std::generic_category(), "cubreachd closed the connection");
  return reply.substr(0, reply.find('\n'));
}

}  // namespace cubreach::daemon
