#pragma once

/// @file
/// The daemon's control socket: a local Unix stream socket (no network listener) that reads
/// one JSON request per line and answers one JSON reply per line. The socket file is created
/// with a configured mode (0660 by default) and group, and each peer's credentials
/// (SO_PEERCRED) are checked against the daemon's user and the configured group before any
/// request is read.

#include <sys/socket.h>
#include <sys/types.h>

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/protocol.h"

namespace cubreach::daemon {

/// Who may talk to the daemon: its own user, root, and members of one group.
class PeerPolicy {
 public:
  /// `group` empty: only the daemon's user and root. Throws if the group does not exist.
  explicit PeerPolicy(const std::string& group);
  /// Whether a peer with these credentials may connect; `why` says why not.
  bool Allows(uid_t uid, gid_t gid, std::string* why) const;
  gid_t group_id() const { return group_id_; }
  bool has_group() const { return has_group_; }

 private:
  uid_t own_uid_;
  bool has_group_{false};
  gid_t group_id_{0};
  std::string group_name_;
};

struct ControlSocketOptions {
  std::filesystem::path path{"/run/cubreach/cubreachd.sock"};
  unsigned mode{0660};
  std::string group{};
  /// Connections served at once. Beyond them, kReservedConnections more are taken for the
  /// operator's hold, idle and shutdown only: one such request within reserved_timeout_s,
  /// answered, then closed; anything else is refused there.
  int max_clients{8};
  /// A connection that sends nothing for this long is closed [s].
  double idle_timeout_s{60.0};
  /// A request line begun must end (newline) within this long, else the connection is
  /// closed (a slow or stuck client holds no slot) [s].
  double request_timeout_s{5.0};
  double reserved_timeout_s{2.0};
};

/// Connections kept beyond max_clients for hold, idle and shutdown.
inline constexpr int kReservedConnections = 2;

/// Serves the socket on its own thread; `handler` runs on that thread, one request at a time.
class ControlSocket {
 public:
  using Handler = std::function<nlohmann::json(const Request&)>;

  /// Binds and listens (removing a stale socket file left by a previous run). Throws
  /// std::system_error naming the path when it cannot.
  ControlSocket(const ControlSocketOptions& options, Handler handler);
  ControlSocket(const ControlSocket&) = delete;
  ControlSocket& operator=(const ControlSocket&) = delete;
  ~ControlSocket();  ///< stops the thread, closes every connection, removes the socket file

  void Start();
  void Stop();

  std::uint64_t requests_served() const { return requests_.load(); }
  std::uint64_t peers_refused() const { return refused_.load(); }
  std::uint64_t bad_requests() const { return bad_requests_.load(); }
  /// Connections closed because they were idle or slow.
  std::uint64_t clients_dropped() const { return dropped_.load(); }

 private:
  void Serve();

  ControlSocketOptions options_;
  Handler handler_;
  PeerPolicy policy_;
  int listen_fd_{-1};
  int wake_fd_{-1};  // eventfd that interrupts poll() on Stop
  std::thread thread_;
  std::atomic<std::uint64_t> requests_{0};
  std::atomic<std::uint64_t> refused_{0};
  std::atomic<std::uint64_t> bad_requests_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

/// Client side (used by `cubreach ctl`): sends one request line, returns the reply line.
/// Throws std::runtime_error with a helpful message when the daemon cannot be reached.
std::string SendRequest(const std::filesystem::path& socket_path, const std::string& line,
                        int timeout_ms);

}  // namespace cubreach::daemon
