// cubreachd as a real process on the fake backend: real signals (SIGTERM, SIGINT, SIGHUP), the
// control socket, and systemd's notification protocol played by the test (an AF_UNIX datagram
// socket at $NOTIFY_SOCKET). Everything is polled with generous deadlines: the machine is
// shared and slow.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/ptrace.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/control_socket.h"
#include "tests/support/build_paths.h"

namespace cubreach::daemon {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
constexpr auto kDeadline = 30s;

std::string Config(const std::filesystem::path& socket, const std::string& safety) {
  return "loop:\n  period_s: 0.002\n"
         "realtime:\n  priority: 0\n"
         "logging:\n  level: info\n"
         "robot:\n  backend: fake\n  options:\n    groups:\n"
         "      right_arm: {num_joints: 7}\n      head: {num_joints: 6}\n"
         "control:\n  socket: " +
         socket.string() +
         "\n"
         // A loaded test machine overruns now and then: that is not what these tests are about.
         "safety:\n  overrun_streak: 100000\n" +
         safety;
}

// One cubreachd, its stdout and stderr into a file, killed at the end if still running.
class Daemon {
 public:
  explicit Daemon(const std::string& name) {
    dir_ = std::filesystem::temp_directory_path() /
           ("cubreachd-test-" + std::to_string(::getpid()) + "-" + name);
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    config_ = dir_ / "cubreachd.yaml";
    socket_ = dir_ / "d.sock";
    log_ = dir_ / "cubreachd.log";
  }
  ~Daemon() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    std::filesystem::remove_all(dir_);
  }

  void WriteConfig(const std::string& safety) { WriteRaw(Config(socket_, safety)); }
  void WriteRaw(const std::string& text) {
    // Written aside, then renamed: the daemon never reads half a file.
    const std::filesystem::path staging = dir_ / "staging.yaml";
    std::ofstream(staging) << text;
    std::filesystem::rename(staging, config_);
  }

  void Start(const std::vector<std::string>& env_extra = {}) {
    std::vector<std::string> env;
    for (char** e = environ; *e != nullptr; ++e) {
      const std::string entry = *e;
      if (entry.starts_with("NOTIFY_SOCKET=") || entry.starts_with("WATCHDOG_")) continue;
      env.push_back(entry);
    }
    env.insert(env.end(), env_extra.begin(), env_extra.end());
    std::vector<char*> envp;
    for (std::string& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    std::string program = CUBREACHD_EXE;
    std::string config_flag = "--config";
    std::string config = config_.string();
    std::vector<char*> argv{program.data(), config_flag.data(), config.data(), nullptr};
    const int log_fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    ASSERT_GE(log_fd, 0);
    pid_ = ::fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      ::dup2(log_fd, STDOUT_FILENO);
      ::dup2(log_fd, STDERR_FILENO);
      // The test runner may block signals; the daemon must start with its own mask.
      sigset_t none;
      sigemptyset(&none);
      ::sigprocmask(SIG_SETMASK, &none, nullptr);
      ::execve(argv[0], argv.data(), envp.data());
      ::_exit(127);
    }
    ::close(log_fd);
  }

  pid_t pid() const { return pid_; }
  const std::filesystem::path& config() const { return config_; }
  std::string Log() const {
    std::ifstream in(log_);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }
  bool Alive() {
    if (exited_) return false;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      status_ = status;
      return false;
    }
    return true;
  }
  /// The wait status once it exited within `timeout`.
  std::optional<int> WaitExit(std::chrono::seconds timeout = kDeadline) {
    const auto deadline = Clock::now() + timeout;
    while (Alive()) {
      if (Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(10ms);
    }
    return status_;
  }

  const std::filesystem::path& socket() const { return socket_; }
  nlohmann::json Ask(const std::string& command) {
    const std::string line = R"({"id":1,"command":")" + command + R"("})";
    return nlohmann::json::parse(SendRequest(socket_, line, 10000));
  }
  /// Polls `status` until `done(result)` or the deadline; returns the last status reply.
  template <typename Done>
  nlohmann::json WaitStatus(Done done) {
    const auto deadline = Clock::now() + kDeadline;
    nlohmann::json reply;
    while (Clock::now() < deadline && Alive()) {
      try {
        reply = Ask("status");
        if (reply["ok"] == true && done(reply["result"])) return reply;
      } catch (const std::exception&) {
        // Not listening yet.
      }
      std::this_thread::sleep_for(20ms);
    }
    return reply;
  }
  nlohmann::json WaitRunning() {
    return WaitStatus([](const nlohmann::json& r) { return r["running"] == true; });
  }
  /// Polls the log until it contains `text`.
  bool WaitLog(const std::string& text) {
    const auto deadline = Clock::now() + kDeadline;
    while (Clock::now() < deadline) {
      if (Log().find(text) != std::string::npos) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

 private:
  std::filesystem::path dir_, config_, socket_, log_;
  pid_t pid_{-1};
  bool exited_{false};
  int status_{0};
};

void ExpectCleanExit(Daemon& daemon) {
  const std::optional<int> status = daemon.WaitExit();
  ASSERT_TRUE(status) << "still running\n" << daemon.Log();
  EXPECT_TRUE(WIFEXITED(*status)) << "wait status " << *status << "\n" << daemon.Log();
  EXPECT_EQ(WEXITSTATUS(*status), 0) << daemon.Log();
}

TEST(Cubreachd, EnablesItsJointGroupsSoThatHoldIsObeyed) {
  Daemon daemon("enable");
  daemon.WriteConfig("");
  daemon.Start();
  const nlohmann::json status = daemon.WaitRunning();
  ASSERT_EQ(status["result"]["running"], true) << status.dump() << daemon.Log();
  for (const auto& group : status["result"]["groups"]) EXPECT_EQ(group["enabled"], true);
  const nlohmann::json hold = daemon.Ask("hold");
  ASSERT_EQ(hold["ok"], true) << hold.dump();
  EXPECT_EQ(hold["result"]["state"], "HOLD");
  EXPECT_FALSE(hold["result"].contains("posture_refused")) << hold.dump();
  const nlohmann::json after = daemon.Ask("status");
  for (const auto& group : after["result"]["groups"]) {
    EXPECT_EQ(group["mode"], "position") << after.dump();
    EXPECT_EQ(group["last_command"], "ok") << after.dump();
  }
  // The ball is the simulator's to move; on another backend it is the operator's.
  const nlohmann::json ball = nlohmann::json::parse(
      SendRequest(daemon.socket(), R"({"id":2,"command":"ball","action":"aside"})", 10000));
  EXPECT_EQ(ball["ok"], false) << ball.dump();
  EXPECT_NE(ball.value("error", "").find("'ball' moves the sim backend's ball; the fake backend's"),
            std::string::npos)
      << ball.dump();
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
}

// `cubreach ctl --get` and `ctl wait`, the script-facing parts of the client (used by
// scripts/sim-vcan-bringup.sh --run), against the daemon on the fake backend.
TEST(Cubreachd, CtlGetPrintsValuesAndWaitWaitsOutAState) {
  Daemon daemon("ctl-get");
  daemon.WriteConfig("");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();
  const std::string ctl = std::string(CUBREACH_EXE) + " ctl --socket " + daemon.socket().string();
  const auto run = [&](const std::string& args, int* code) {
    std::string out;
    FILE* pipe = ::popen((ctl + " " + args + " 2>&1").c_str(), "r");
    char buffer[4096];
    for (std::size_t n; (n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0;) out.append(buffer, n);
    const int status = ::pclose(pipe);
    *code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return out;
  };
  int code = -1;
  const std::string state = daemon.Ask("status")["result"]["state"].get<std::string>();
  EXPECT_EQ(run("--get /state --get /groups/0/enabled status", &code), state + "\ntrue\n");
  EXPECT_EQ(code, 0);
  // Waiting out the state the daemon is in ends at the timeout, with the status printed.
  const auto started = Clock::now();
  std::string out = run("--get /state wait --while " + state + " --timeout 0.5", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find(state + "\n"), std::string::npos) << out;
  EXPECT_NE(out.find("cubreach: still " + state + " after 0.5 s"), std::string::npos) << out;
  EXPECT_GE(Clock::now() - started, 500ms);
  // Another state: it returns at once.
  ASSERT_EQ(daemon.Ask("hold")["ok"], true);
  out = run("--get /state wait --while " + state + " --timeout 30", &code);
  EXPECT_EQ(code, 0) << out;
  EXPECT_EQ(out, "HOLD\n");
  // The fake backend's daemon has no activities: /activity stays null, waited for in vain.
  out = run("--get /activity wait --while HOLD --until /activity --timeout 0.3", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find("null\n"), std::string::npos) << out;
  EXPECT_NE(out.find("still HOLD, /activity unset after 0.3 s"), std::string::npos) << out;
  out = run("--get /no/such status", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find("--get /no/such: the reply has no such value"), std::string::npos) << out;
  out = run("--get state status", &code);
  EXPECT_EQ(code, 2) << out;
  EXPECT_NE(out.find("--get state: not a JSON pointer"), std::string::npos) << out;
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
}

TEST(Cubreachd, SigtermPutsTheArmInItsSafeStateFlushesTheLogAndExitsZero) {
  Daemon daemon("sigterm");
  daemon.WriteConfig("  safe_state: hold\n");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
  const std::string log = daemon.Log();
  EXPECT_NE(log.find("the arm to its safe state (hold), taken by 2 of 2 joint groups"),
            std::string::npos)
      << log;
  // The last line cubreachd logs is there: the log was flushed before the exit.
  EXPECT_NE(log.find("cubreachd: stopped after"), std::string::npos) << log;
}

TEST(Cubreachd, SigintWithIdleAsTheSafeStateIdlesTheArm) {
  Daemon daemon("sigint");
  daemon.WriteConfig("  safe_state: idle\n");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();
  ASSERT_EQ(daemon.Ask("hold")["ok"], true);
  ::kill(daemon.pid(), SIGINT);
  ExpectCleanExit(daemon);
  EXPECT_NE(daemon.Log().find("the arm to its safe state (idle), taken by 2 of 2 joint groups"),
            std::string::npos)
      << daemon.Log();
}

TEST(Cubreachd, ShutdownIsRepliedToThenTakesTheSamePathAsSigterm) {
  Daemon daemon("shutdown");
  daemon.WriteConfig("");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();
  const nlohmann::json reply = daemon.Ask("shutdown");
  ASSERT_EQ(reply["ok"], true) << reply.dump();
  EXPECT_EQ(reply["result"]["stopping"], true);
  EXPECT_EQ(reply["result"]["safe_state"], "hold");
  ExpectCleanExit(daemon);
  const std::string log = daemon.Log();
  EXPECT_NE(log.find("shutdown requested over the control socket"), std::string::npos) << log;
  EXPECT_NE(log.find("the arm to its safe state (hold), taken by 2 of 2 joint groups"),
            std::string::npos)
      << log;
}

TEST(Cubreachd, ReloadAppliesATunableAndSaysWhichKeysNeedARestart) {
  Daemon daemon("reload");
  daemon.WriteConfig("");
  daemon.Start();
  const nlohmann::json before = daemon.WaitRunning();
  ASSERT_EQ(before["result"]["running"], true) << daemon.Log();
  EXPECT_EQ(before["result"]["tunables"]["safety"]["safe_state"], "hold");
  std::string text = Config(daemon.config().parent_path() / "d.sock",
                            "  safe_state: idle\nlimits:\n  max_velocity_deg_s: 25\n");
  text.replace(text.find("period_s: 0.002"), 15, "period_s: 0.004");
  daemon.WriteRaw(text);
  const nlohmann::json reply = daemon.Ask("reload");
  ASSERT_EQ(reply["ok"], true) << reply.dump() << daemon.Log();
  const std::vector<std::string> restart = reply["result"]["needs_restart"];
  EXPECT_EQ(restart, std::vector<std::string>{"loop.period_s changed: needs a restart"});
  const nlohmann::json after = daemon.Ask("status");
  EXPECT_EQ(after["result"]["tunables"]["safety"]["safe_state"], "idle") << after.dump();
  EXPECT_EQ(after["result"]["safe_state"], "idle");
  EXPECT_EQ(after["result"]["tunables"]["limits"]["max_velocity_deg_s"], 25.0);
  EXPECT_EQ(after["result"]["tunables"]["generation"], 1);
  EXPECT_EQ(after["result"]["loop"]["period_s"], 0.002) << "not applied";
  // The reloaded safe state is the one a shutdown uses.
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
  EXPECT_NE(daemon.Log().find("safe state (idle), taken by 2 of 2"), std::string::npos);
}

TEST(Cubreachd, ReloadOfABrokenFileKeepsTheRunningConfigAndSaysFileLineKey) {
  Daemon daemon("reload-broken");
  daemon.WriteConfig("  safe_state: hold\n");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();
  daemon.WriteConfig("  safe_state: sideways\n");
  const std::string common = Config("x", "");
  const int line = static_cast<int>(std::count(common.begin(), common.end(), '\n')) + 1;
  const nlohmann::json reply = daemon.Ask("reload");
  ASSERT_EQ(reply["ok"], false) << reply.dump();
  const std::string error = reply["error"];
  EXPECT_NE(error.find(daemon.config().string() + ":" + std::to_string(line) + ":"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("safety.safe_state"), std::string::npos) << error;
  const nlohmann::json status = daemon.Ask("status");
  EXPECT_EQ(status["result"]["tunables"]["safety"]["safe_state"], "hold");
  EXPECT_EQ(status["result"]["tunables"]["generation"], 0);
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
}

TEST(Cubreachd, SighupWithABrokenConfigKeepsRunningAndLogsTheError) {
  Daemon daemon("sighup");
  daemon.WriteConfig("");
  daemon.Start();
  ASSERT_EQ(daemon.WaitRunning()["result"]["running"], true) << daemon.Log();

  daemon.WriteConfig("  model_output_bound: 0\n");  // below its range
  ::kill(daemon.pid(), SIGHUP);
  ASSERT_TRUE(daemon.WaitLog("reload refused, the running config is kept")) << daemon.Log();
  const std::string log = daemon.Log();
  const std::string common = Config("x", "");
  const int line = static_cast<int>(std::count(common.begin(), common.end(), '\n')) + 1;
  EXPECT_NE(log.find(daemon.config().string() + ":" + std::to_string(line) + ":"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("safety.model_output_bound"), std::string::npos) << log;
  EXPECT_TRUE(daemon.Alive());
  const nlohmann::json status = daemon.Ask("status");
  ASSERT_EQ(status["ok"], true);
  EXPECT_EQ(status["result"]["tunables"]["generation"], 0);
  EXPECT_EQ(status["result"]["tunables"]["safety"]["model_output_bound"], 10000.0);

  // A good file on the next SIGHUP is taken.
  daemon.WriteConfig("  model_output_bound: 500\n");
  ::kill(daemon.pid(), SIGHUP);
  const nlohmann::json reloaded =
      daemon.WaitStatus([](const nlohmann::json& r) { return r["tunables"]["generation"] == 1; });
  EXPECT_EQ(reloaded["result"]["tunables"]["safety"]["model_output_bound"], 500.0)
      << reloaded.dump();
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
}

// Plays systemd: the datagram socket at $NOTIFY_SOCKET, every message with its arrival time.
class FakeSystemd {
 public:
  explicit FakeSystemd(const std::string& name) {
    path_ = std::filesystem::temp_directory_path() /
            ("cubreachd-notify-" + std::to_string(::getpid()) + "-" + name);
    std::filesystem::remove(path_);
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strncpy(address.sun_path, path_.c_str(), sizeof(address.sun_path) - 1);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
    // The kernel stamps each datagram on arrival: the gaps between pings do not depend on
    // when this (possibly descheduled) test gets round to reading them.
    const int on = 1;
    EXPECT_EQ(::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on)), 0);
  }
  ~FakeSystemd() {
    ::close(fd_);
    std::filesystem::remove(path_);
  }
  const std::filesystem::path& path() const { return path_; }
  struct Message {
    std::string text;
    double arrived_s;  ///< the kernel's receive time stamp (CLOCK_REALTIME) [s]
  };
  void Collect() {
    while (true) {
      char buffer[4096];
      alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
      iovec iov{buffer, sizeof(buffer)};
      msghdr message{};
      message.msg_iov = &iov;
      message.msg_iovlen = 1;
      message.msg_control = control;
      message.msg_controllen = sizeof(control);
      const ssize_t n = ::recvmsg(fd_, &message, 0);
      if (n <= 0) return;
      double arrived = -1.0;
      for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
          timespec t{};
          std::memcpy(&t, CMSG_DATA(c), sizeof(t));
          arrived = static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
        }
      }
      EXPECT_GE(arrived, 0.0) << "no receive time stamp";
      messages_.push_back({std::string(buffer, static_cast<std::size_t>(n)), arrived});
    }
  }
  /// Collects until `done(messages)` or the deadline.
  template <typename Done>
  bool WaitFor(Done done) {
    const auto deadline = Clock::now() + kDeadline;
    while (Clock::now() < deadline) {
      Collect();
      if (done(messages_)) return true;
      std::this_thread::sleep_for(5ms);
    }
    return false;
  }
  const std::vector<Message>& messages() const { return messages_; }

 private:
  std::filesystem::path path_;
  int fd_{-1};
  std::vector<Message> messages_;
};

int Count(const std::vector<FakeSystemd::Message>& messages, const std::string& prefix) {
  return static_cast<int>(std::count_if(messages.begin(), messages.end(),
                                        [&](const auto& m) { return m.text.starts_with(prefix); }));
}

TEST(Cubreachd, TellsSystemdReadyAndItsStatusAndPingsTheWatchdogAtItsInterval) {
  FakeSystemd systemd("notify");
  Daemon daemon("notify");
  daemon.WriteConfig("");
  // WatchdogSec=1: pings every 0.5 s.
  daemon.Start({"NOTIFY_SOCKET=" + systemd.path().string(), "WATCHDOG_USEC=1000000"});
  const bool enough = systemd.WaitFor([](const auto& m) {
    return Count(m, "READY=1") >= 1 && Count(m, "STATUS=") >= 1 && Count(m, "WATCHDOG=1") >= 6;
  });
  const auto& messages = systemd.messages();
  std::string all;
  for (const auto& m : messages) all += m.text + " | ";
  ASSERT_TRUE(enough) << all << "\n" << daemon.Log();

  // READY comes first, with a status line saying the state and the cycle.
  ASSERT_TRUE(messages[0].text.starts_with("READY=1\nSTATUS=IDLE, cycle ")) << all;
  const auto status = std::find_if(messages.begin(), messages.end(),
                                   [](const auto& m) { return m.text.starts_with("STATUS="); });
  EXPECT_TRUE(status->text.starts_with("STATUS=IDLE, cycle ")) << status->text;
  // Pings at about the interval (0.5 s): never faster, and on average not much slower.
  std::vector<double> pings;
  for (const auto& m : messages) {
    if (m.text == "WATCHDOG=1") pings.push_back(m.arrived_s);
  }
  ASSERT_GE(pings.size(), 6u);
  std::vector<double> gaps;
  for (std::size_t i = 1; i < pings.size(); ++i) gaps.push_back(pings[i] - pings[i - 1]);
  std::sort(gaps.begin(), gaps.end());
  EXPECT_GE(gaps.front(), 0.4) << ::testing::PrintToString(gaps);
  EXPECT_LE(gaps[gaps.size() / 2], 1.0) << ::testing::PrintToString(gaps);

  // A state change shows in the next STATUS line.
  ASSERT_EQ(daemon.Ask("hold")["ok"], true);
  EXPECT_TRUE(systemd.WaitFor([](const auto& m) {
    return std::any_of(m.begin(), m.end(),
                       [](const auto& x) { return x.text.starts_with("STATUS=HOLD, cycle "); });
  }));

  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
  systemd.Collect();
  EXPECT_EQ(Count(systemd.messages(), "STOPPING=1"), 1);
}

double RealtimeNow() {
  timespec t{};
  ::clock_gettime(CLOCK_REALTIME, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// The thread of `pid` called `name` (cubreachd names its loop thread), or -1.
pid_t FindThread(pid_t pid, const std::string& name) {
  const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
  for (const auto& task : std::filesystem::directory_iterator(tasks)) {
    std::ifstream comm(task.path() / "comm");
    std::string line;
    std::getline(comm, line);
    if (line == name) return static_cast<pid_t>(std::stol(task.path().filename().string()));
  }
  return -1;
}

int CountAfter(const std::vector<FakeSystemd::Message>& messages, const std::string& prefix,
               double after_s) {
  return static_cast<int>(std::count_if(messages.begin(), messages.end(), [&](const auto& m) {
    return m.arrived_s > after_s && m.text.starts_with(prefix);
  }));
}

// A stalled loop: only the loop's thread is stopped (ptrace's group-stop-free interrupt of
// that one thread; SIGSTOP would stop every thread, the pinging one too). The pings stop while
// the main thread, still running, keeps sending STATUS lines whose cycle no longer moves; they
// come back once the thread runs again.
TEST(Cubreachd, WatchdogPingsStopWhileOnlyTheLoopThreadIsStoppedAndResumeAfter) {
  FakeSystemd systemd("stall");
  Daemon daemon("stall");
  daemon.WriteConfig("");
  daemon.Start({"NOTIFY_SOCKET=" + systemd.path().string(), "WATCHDOG_USEC=400000"});
  ASSERT_TRUE(systemd.WaitFor([](const auto& m) { return Count(m, "WATCHDOG=1") >= 3; }))
      << daemon.Log();
  const pid_t rt = FindThread(daemon.pid(), "cubreachd-rt");
  ASSERT_GT(rt, 0) << "no thread named cubreachd-rt";
  if (::ptrace(PTRACE_SEIZE, rt, nullptr, nullptr) != 0) {
    GTEST_SKIP() << "ptrace not permitted here: " << std::strerror(errno);
  }
  ASSERT_EQ(::ptrace(PTRACE_INTERRUPT, rt, nullptr, nullptr), 0) << std::strerror(errno);
  int wait_status = 0;
  ASSERT_EQ(::waitpid(rt, &wait_status, __WALL), rt);
  ASSERT_TRUE(WIFSTOPPED(wait_status));
  const double stalled = RealtimeNow();

  // Three STATUS lines after the stop (about 3 s, 7 ping intervals of 0.2 s): the main thread
  // runs; the loop does not.
  const bool statuses =
      systemd.WaitFor([&](const auto& m) { return CountAfter(m, "STATUS=", stalled) >= 3; });
  const double resumed = RealtimeNow();
  EXPECT_EQ(::ptrace(PTRACE_DETACH, rt, nullptr, nullptr), 0) << std::strerror(errno);
  ASSERT_TRUE(statuses) << daemon.Log();
  // At most one ping right after the stop (the counter had advanced since the previous one).
  EXPECT_LE(CountAfter(systemd.messages(), "WATCHDOG=1", stalled), 1);
  std::vector<std::string> lines;
  for (const auto& m : systemd.messages()) {
    if (m.arrived_s > stalled + 1.5 && m.text.starts_with("STATUS=")) lines.push_back(m.text);
  }
  ASSERT_GE(lines.size(), 2u);
  EXPECT_EQ(lines.front(), lines.back()) << "the cycle in STATUS does not move while stalled";

  // Running again: the pings come back.
  EXPECT_TRUE(systemd.WaitFor([&](const auto& m) {
    return CountAfter(m, "WATCHDOG=1", resumed) >= 3;
  })) << daemon.Log();
  ::kill(daemon.pid(), SIGTERM);
  ExpectCleanExit(daemon);
}

}  // namespace
}  // namespace cubreach::daemon
