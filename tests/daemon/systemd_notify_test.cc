#include "apps/cubreachd/systemd_notify.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace cubreach::daemon {
namespace {

// Plays systemd's part: a datagram socket at $NOTIFY_SOCKET that collects what the daemon says.
class FakeSystemd {
 public:
  FakeSystemd() {
    path_ = std::filesystem::temp_directory_path() / ("cubreach-notify-" + std::to_string(::getpid()));
    std::filesystem::remove(path_);
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strcpy(address.sun_path, path_.c_str());
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
    ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
    ::setenv("WATCHDOG_USEC", "2000000", 1);
    ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  }
  ~FakeSystemd() {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    ::close(fd_);
    std::filesystem::remove(path_);
  }
  std::vector<std::string> Messages() {
    std::vector<std::string> out;
    char buffer[1024];
    ssize_t n;
    while ((n = ::recv(fd_, buffer, sizeof(buffer), 0)) > 0) out.emplace_back(buffer, static_cast<std::size_t>(n));
    return out;
  }

 private:
  std::filesystem::path path_;
  int fd_{-1};
};

TEST(SystemdNotifier, SaysReadyStatusAndPingsOnlyWhileTheLoopProgresses) {
  FakeSystemd systemd;
  SystemdNotifier notifier;
  ASSERT_TRUE(notifier.active());
  EXPECT_EQ(notifier.watchdog_interval(), std::chrono::microseconds(1'000'000));
  notifier.Ready("loop running");
  notifier.Status("REACHING");
  EXPECT_TRUE(notifier.PingIfProgressing(10));
  EXPECT_TRUE(notifier.PingIfProgressing(25));
  EXPECT_FALSE(notifier.PingIfProgressing(25)) << "stalled loop: no ping";
  EXPECT_TRUE(notifier.PingIfProgressing(26));
  notifier.Stopping();
  const std::vector<std::string> messages = systemd.Messages();
  ASSERT_EQ(messages.size(), 6u);
  EXPECT_EQ(messages[0], "READY=1\nSTATUS=loop running");
  EXPECT_EQ(messages[1], "STATUS=REACHING");
  EXPECT_EQ(messages[2], "WATCHDOG=1");
  EXPECT_EQ(messages[4], "WATCHDOG=1");
  EXPECT_EQ(messages[5], "STOPPING=1");
}

TEST(SystemdNotifier, DoesNothingWithoutSystemd) {
  ::unsetenv("NOTIFY_SOCKET");
  SystemdNotifier notifier;
  EXPECT_FALSE(notifier.active());
  EXPECT_FALSE(notifier.PingIfProgressing(1));
}

}  // namespace
}  // namespace cubreach::daemon
