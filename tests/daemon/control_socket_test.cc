#include "apps/cubreachd/control_socket.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>

namespace cubreach::daemon {
namespace {

namespace fs = std::filesystem;

fs::path SocketPath(const std::string& name) {
  return fs::temp_directory_path() / ("cubreach-test-" + std::to_string(::getpid()) + "-" + name + ".sock");
}

nlohmann::json EchoHandler(const Request& r) {
  return OkReply(r.id, {{"command", std::string(ToString(r.command))}});
}

TEST(ControlSocket, AnswersOneJsonLinePerRequestAndCreatesTheSocketWithItsMode) {
  ControlSocketOptions options;
  options.path = SocketPath("answers");
  options.mode = 0660;
  ControlSocket socket(options, EchoHandler);
  socket.Start();
  struct stat st{};
  ASSERT_EQ(::stat(options.path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0660u);

  const auto reply = nlohmann::json::parse(SendRequest(options.path, R"({"id":3,"command":"status"})", 2000));
  EXPECT_EQ(reply["id"], 3);
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"]["command"], "status");

  const auto bad = nlohmann::json::parse(SendRequest(options.path, R"({"command":"fly"})", 2000));
  EXPECT_EQ(bad["ok"], false);
  EXPECT_NE(bad["error"].get<std::string>().find("unknown command 'fly'"), std::string::npos);
  // Invalid UTF-8 echoed back in an error must not break the reply.
  const auto binary = nlohmann::json::parse(SendRequest(options.path, "{\"command\":\"\xff\xfe\"}", 2000));
  EXPECT_EQ(binary["ok"], false);
  EXPECT_EQ(socket.requests_served(), 1u);
  EXPECT_EQ(socket.bad_requests(), 2u);
}

TEST(ControlSocket, HandlerExceptionBecomesAnErrorReply) {
  ControlSocketOptions options;
  options.path = SocketPath("throws");
  ControlSocket socket(options, [](const Request&) -> nlohmann::json { throw std::runtime_error("boom"); });
  socket.Start();
  const auto reply = nlohmann::json::parse(SendRequest(options.path, R"({"command":"train"})", 2000));
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"], "boom");
}

TEST(ControlSocket, OversizedRequestGetsAnErrorAndTheServerKeepsServing) {
  ControlSocketOptions options;
  options.path = SocketPath("oversized");
  ControlSocket socket(options, EchoHandler);
  socket.Start();
  const std::string huge(kMaxRequestBytes * 2, 'x');  // no newline: never a complete line
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strcpy(address.sun_path, options.path.c_str());
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  std::size_t sent = 0;
  while (sent < huge.size()) {
    const ssize_t n = ::send(fd, huge.data() + sent, huge.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server closed the connection
    sent += static_cast<std::size_t>(n);
  }
  char reply[512] = {};
  const ssize_t n = ::recv(fd, reply, sizeof(reply) - 1, 0);
  ::close(fd);
  ASSERT_GT(n, 0);
  EXPECT_NE(std::string(reply).find("exceeds"), std::string::npos) << reply;
  EXPECT_EQ(nlohmann::json::parse(SendRequest(options.path, R"({"command":"status"})", 2000))["ok"], true);
}

int Connect(const fs::path& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strcpy(address.sun_path, path.c_str());
  EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  return fd;
}

// What the server sends before it closes the connection (blocking until then).
std::string ReadUntilClosed(int fd) {
  std::string text;
  char chunk[512];
  while (true) {
    const ssize_t n = ::recv(fd, chunk, sizeof(chunk), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    text.append(chunk, static_cast<std::size_t>(n));
  }
  return text;
}

// Every slot taken by clients that never speak: the operator's hold, idle and shutdown still
// get through (on the connections kept beyond max_clients), anything else is refused there.
TEST(ControlSocket, IdleClientsInEverySlotLeaveHoldIdleAndShutdownAWayIn) {
  ControlSocketOptions options;
  options.path = SocketPath("reserved");
  options.max_clients = 3;
  ControlSocket socket(options, EchoHandler);
  socket.Start();
  std::vector<int> idle;
  for (int i = 0; i < options.max_clients; ++i) idle.push_back(Connect(options.path));
  // Served in order: once this status is answered, the three idle ones hold their slots.
  for (const char* command : {"hold", "idle", "shutdown"}) {
    const auto reply = nlohmann::json::parse(
        SendRequest(options.path, fmt::format(R"({{"command":"{}"}})", command), 2000));
    EXPECT_EQ(reply["ok"], true) << command << ": " << reply.dump();
    EXPECT_EQ(reply["result"]["command"], command);
  }
  const auto status =
      nlohmann::json::parse(SendRequest(options.path, R"({"command":"status"})", 2000));
  EXPECT_EQ(status["ok"], false) << status.dump();
  EXPECT_NE(status["error"].get<std::string>().find("only hold, idle and shutdown are served"),
            std::string::npos)
      << status.dump();
  for (int fd : idle) ::close(fd);
}

TEST(ControlSocket, IdleAndSlowClientsAreClosedWithTheReason) {
  ControlSocketOptions options;
  options.path = SocketPath("timeouts");
  options.idle_timeout_s = 0.2;
  options.request_timeout_s = 0.2;
  ControlSocket socket(options, EchoHandler);
  socket.Start();
  const int silent = Connect(options.path);
  const int slow = Connect(options.path);
  ASSERT_EQ(::send(slow, "{\"command\":", 11, MSG_NOSIGNAL), 11);  // and never the rest
  EXPECT_NE(ReadUntilClosed(silent).find("closed: idle for too long"), std::string::npos);
  EXPECT_NE(ReadUntilClosed(slow).find("closed: a request that did not end in time"),
            std::string::npos);
  ::close(silent);
  ::close(slow);
  EXPECT_EQ(socket.clients_dropped(), 2u);
  // A client that keeps talking stays.
  EXPECT_EQ(nlohmann::json::parse(SendRequest(options.path, R"({"command":"status"})", 2000))["ok"],
            true);
}

TEST(ControlSocket, PeerPolicyAcceptsOwnUserAndRootOnly) {
  PeerPolicy policy("");
  std::string why;
  EXPECT_TRUE(policy.Allows(::geteuid(), ::getegid(), &why));
  EXPECT_TRUE(policy.Allows(0, 0, &why));
  EXPECT_FALSE(policy.Allows(54321, 54321, &why));
  EXPECT_NE(why.find("uid 54321 is not the daemon's user"), std::string::npos) << why;
  EXPECT_THROW(PeerPolicy("no-such-group-cubreach"), std::invalid_argument);
}

// A real peer of another user: a child process that drops to uid/gid 65534 ("nobody") and
// connects. The socket file is made world-writable here so that the refusal comes from the
// SO_PEERCRED check, not from the file's mode. Needs root (to change user), as CI has.
TEST(ControlSocket, RefusesAPeerOfAnotherUser) {
  ASSERT_EQ(::geteuid(), 0u) << "this test must run as root to impersonate another user";
  ControlSocketOptions options;
  options.path = SocketPath("peers");
  options.mode = 0666;
  // Fork before the server thread exists (a child forked from a threaded process may inherit
  // locks held by other threads, the allocator's among them); the child waits for the socket.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(10);
    for (int attempt = 0; attempt < 100; ++attempt) {
      try {
        const std::string reply = SendRequest(options.path, R"({"command":"status"})", 2000);
        ::_exit(reply.find("permission denied") != std::string::npos ? 0 : 11);
      } catch (const std::system_error& e) {
        if (e.code().value() != ENOENT && e.code().value() != ECONNREFUSED) ::_exit(12);
        ::usleep(20'000);  // not listening yet
      } catch (...) {
        ::_exit(12);
      }
    }
    ::_exit(12);
  }
  ControlSocket socket(options, EchoHandler);
  socket.Start();
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: could not drop privileges, 11: not refused, 12: no reply";
  EXPECT_EQ(socket.peers_refused(), 1u);
  EXPECT_EQ(socket.requests_served(), 0u);
}

TEST(ControlSocket, ModeKeepsOtherUsersOutAtTheFileLevel) {
  ASSERT_EQ(::geteuid(), 0u) << "this test must run as root to impersonate another user";
  ControlSocketOptions options;
  options.path = SocketPath("mode");
  ControlSocket socket(options, EchoHandler);  // 0660, root's group
  socket.Start();
  const pid_t child = ::fork();
  if (child == 0) {
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(10);
    try {
      (void)SendRequest(options.path, R"({"command":"status"})", 2000);
      ::_exit(11);
    } catch (const std::system_error& e) {
      ::_exit(e.code().value() == EACCES ? 0 : 12);
    }
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_EQ(WEXITSTATUS(status), 0) << "11: connected, 12: other error";
}

TEST(ControlSocket, StaleSocketFileIsReplacedButALiveDaemonIsNot) {
  ControlSocketOptions options;
  options.path = SocketPath("stale");
  {
    ControlSocket first(options, EchoHandler);
    first.Start();
    EXPECT_THROW(ControlSocket(options, EchoHandler), std::runtime_error);
  }
  // Leave a stale socket file behind, as after a crash.
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strcpy(address.sun_path, options.path.c_str());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  ::close(fd);
  ASSERT_TRUE(fs::exists(options.path));
  ControlSocket second(options, EchoHandler);
  second.Start();
  EXPECT_EQ(nlohmann::json::parse(SendRequest(options.path, R"({"command":"idle"})", 2000))["ok"], true);
}

TEST(ControlSocket, ClientErrorSaysTheDaemonIsNotReachable) {
  try {
    (void)SendRequest(SocketPath("nobody-listens"), R"({"command":"status"})", 500);
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot reach cubreachd"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cubreach::daemon
