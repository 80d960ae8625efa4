// bench/daemon/daemon_bench: cubreachd under load beside cyclictest, in the same run (issue 8's
// benchmark). It starts the real cubreachd (default config bench/daemon/daemon_bench.yaml: 1 kHz
// on the paced `sim` backend, the eyes rendered at 30 Hz, logging to a file) in a run folder,
// puts the arm on hold, starts a recording, asks `status` at 100 Hz over one connection to the
// control socket, and runs cyclictest at the loop's period, priority and CPUs for the same
// seconds. Then it reads the recording's per-cycle rows and prints the loop's wake-up latency
// distribution against cyclictest's, the overruns and missed periods, the status requests'
// round trips, the records dropped, the daemon's threads and the machine's load.

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/control_socket.h"
#include "bench/rt/cyclictest.h"
#include "rt/clock.h"
#include "rt/timing_stats.h"

namespace {

namespace fs = std::filesystem;
using cubreach::bench::Distribution;
using json = nlohmann::json;

constexpr std::size_t kBins = cubreach::rt::MicrosHistogram::kBins + 1;
const std::vector<double> kQuantiles = {0.5, 0.9, 0.99, 0.999};

std::string UtcNow(const char* format) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[64];
  std::strftime(buffer, sizeof buffer, format, &tm);
  return buffer;
}

std::string ReadFirstLine(const fs::path& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

// ----- the machine's load -----

struct CpuTimes {
  std::uint64_t busy{0}, steal{0}, total{0};
};

CpuTimes ReadCpuTimes() {
  std::ifstream in("/proc/stat");
  std::string cpu;
  in >> cpu;
  std::uint64_t v[10] = {};
  for (auto& x : v) in >> x;
  CpuTimes t;
  for (auto x : v) t.total += x;
  t.busy = t.total - v[3] - v[4];  // minus idle and iowait
  t.steal = v[7];                  // taken by the hypervisor (in a virtual machine)
  return t;
}

// Samples /proc/loadavg every 5 s on its own thread.
class LoadSampler {
 public:
  LoadSampler() : start_cpu_(ReadCpuTimes()), thread_([this] { Run(); }) {}
  ~LoadSampler() { Stop(); }
  void Stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    if (end_cpu_.total == 0) end_cpu_ = ReadCpuTimes();
  }
  std::string Summary() const {
    double lo = 1e9, hi = 0, sum = 0;
    for (double l : samples_) {
      lo = std::min(lo, l);
      hi = std::max(hi, l);
      sum += l;
    }
    const auto total =
        static_cast<double>(std::max<std::uint64_t>(1, end_cpu_.total - start_cpu_.total));
    const double busy = static_cast<double>(end_cpu_.busy - start_cpu_.busy) / total;
    const double steal = static_cast<double>(end_cpu_.steal - start_cpu_.steal) / total;
    return fmt::format(
        "1-min load average over the run: min {:.2f}, mean {:.2f}, max {:.2f} ({} samples, every "
        "5 s) on {} CPUs; all CPUs {:.0f}% busy, {:.1f}% stolen by the hypervisor (/proc/stat)",
        samples_.empty() ? 0.0 : lo,
        samples_.empty() ? 0.0 : sum / static_cast<double>(samples_.size()), hi, samples_.size(),
        std::thread::hardware_concurrency(), 100.0 * busy, 100.0 * steal);
  }

 private:
  void Run() {
    auto next = std::chrono::steady_clock::now();
    while (!stop_.load()) {
      if (std::chrono::steady_clock::now() >= next) {
        samples_.push_back(std::stod(ReadFirstLine("/proc/loadavg")));
        next += std::chrono::seconds(5);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  CpuTimes start_cpu_, end_cpu_;
  std::vector<double> samples_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// ----- the daemon's threads, from /proc -----

struct ThreadInfo {
  int tid{0};
  std::string name;
  std::string policy;  // "SCHED_OTHER", "SCHED_FIFO 80", …
  double cpu_s{0};     // user + system
};

std::vector<ThreadInfo> ReadThreads(pid_t pid) {
  std::vector<ThreadInfo> threads;
  const fs::path task = fs::path("/proc") / std::to_string(pid) / "task";
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(task, ec)) {
    ThreadInfo t;
    t.tid = std::atoi(entry.path().filename().c_str());
    t.name = ReadFirstLine(entry.path() / "comm");
    const std::string stat = ReadFirstLine(entry.path() / "stat");
    const auto close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream fields(stat.substr(close + 2));
    std::vector<std::string> f;
    for (std::string x; fields >> x;) f.push_back(x);
    // f[0] is field 3 (state): utime 14, stime 15, rt_priority 40, policy 41.
    if (f.size() < 39) continue;
    const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
    t.cpu_s = (std::stod(f[11]) + std::stod(f[12])) / tick;
    const int rt_priority = std::stoi(f[37]);
    const int policy = std::stoi(f[38]);
    t.policy = policy == SCHED_FIFO    ? fmt::format("SCHED_FIFO {}", rt_priority)
               : policy == SCHED_RR    ? fmt::format("SCHED_RR {}", rt_priority)
               : policy == SCHED_OTHER ? std::string("SCHED_OTHER")
               : policy == SCHED_BATCH ? std::string("SCHED_BATCH")
               : policy == SCHED_IDLE  ? std::string("SCHED_IDLE")
                                       : fmt::format("policy {}", policy);
    threads.push_back(t);
  }
  std::sort(threads.begin(), threads.end(), [](auto& a, auto& b) { return a.tid < b.tid; });
  return threads;
}

// ----- the daemon -----

pid_t StartDaemon(const fs::path& cubreachd, const fs::path& config, const fs::path& run_dir) {
  const fs::path out = run_dir / "cubreachd.out";
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    if (chdir(run_dir.c_str()) != 0) _exit(126);
    const int fd = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    execl(cubreachd.c_str(), cubreachd.c_str(), "--config", config.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

json Request(const fs::path& socket, const json& request) {
  const std::string line = cubreach::daemon::SendRequest(socket, request.dump(), 5000);
  json reply = json::parse(line, nullptr, false);
  if (reply.is_discarded()) throw std::runtime_error("malformed reply: " + line);
  return reply;
}

json RequireOk(const json& reply, const char* what) {
  if (!reply.value("ok", false)) {
    throw std::runtime_error(
        fmt::format("{} refused: {}", what, reply.value("error", reply.dump())));
  }
  return reply["result"];
}

// ----- the status client: one connection, `status` at a fixed rate -----

struct StatusClientResult {
  std::uint64_t sent{0}, answered{0}, errors{0}, late_ticks{0};
  std::vector<double> rtt_us;
  json last_status;
  std::string failure;
};

// Sends {"id": n, "command": "status"} every `period_ns` (absolute deadlines), waits for each
// reply line before the next request, and times the round trip. A reply that takes longer than
// a period makes the next request wait for the next free tick (counted as late ticks).
StatusClientResult RunStatusClient(const fs::path& socket_path, std::int64_t period_ns,
                                   std::int64_t duration_ns) {
  StatusClientResult r;
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, socket_path.c_str(), sizeof(address.sun_path) - 1);
  if (fd < 0 || connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    r.failure = fmt::format("cannot connect to {}: {}", socket_path.string(), std::strerror(errno));
    if (fd >= 0) close(fd);
    return r;
  }
  r.rtt_us.reserve(static_cast<std::size_t>(duration_ns / period_ns) + 16);
  std::string buffer;
  char chunk[65536];
  const std::int64_t start = cubreach::rt::MonotonicNanos();
  std::int64_t next = start + period_ns;
  const std::int64_t end = start + duration_ns;
  std::uint64_t id = 1000;
  while (next <= end) {
    const timespec t = cubreach::rt::ToTimespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
    }
    const std::string request = fmt::format("{{\"id\": {}, \"command\": \"status\"}}\n", ++id);
    const std::int64_t sent_ns = cubreach::rt::MonotonicNanos();
    if (::send(fd, request.data(), request.size(), MSG_NOSIGNAL) !=
        static_cast<ssize_t>(request.size())) {
      r.failure = fmt::format("send failed: {}", std::strerror(errno));
      break;
    }
    ++r.sent;
    std::size_t newline = std::string::npos;
    while ((newline = buffer.find('\n')) == std::string::npos) {
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 2000) <= 0) {
        r.failure = "no reply within 2 s";
        break;
      }
      const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
      if (n <= 0) {
        r.failure = "the daemon closed the connection";
        break;
      }
      buffer.append(chunk, static_cast<std::size_t>(n));
    }
    if (newline == std::string::npos) break;
    const std::int64_t replied_ns = cubreach::rt::MonotonicNanos();
    const std::string line = buffer.substr(0, newline);
    buffer.erase(0, newline + 1);
    json reply = json::parse(line, nullptr, false);
    if (!reply.is_discarded() && reply.value("ok", false) && reply.value("id", 0ULL) == id) {
      ++r.answered;
      r.rtt_us.push_back(static_cast<double>(replied_ns - sent_ns) * 1e-3);
      r.last_status = std::move(reply["result"]);
    } else {
      ++r.errors;
    }
    next += period_ns;
    const std::int64_t now = cubreach::rt::MonotonicNanos();
    while (next < now) {  // the reply came later than the next tick: skip to a free one
      next += period_ns;
      ++r.late_ticks;
    }
  }
  close(fd);
  return r;
}

// ----- the recording's rows -----

struct LoopRows {
  Distribution wake;
  Distribution compute;
  std::uint64_t rows{0}, overruns{0}, missed_periods{0}, cycles_with_missed{0};
  std::uint64_t first_cycle{0}, last_cycle{0};
  std::vector<std::string> overrun_rows;  // the first 20: when, and whether waking or working
};

void AddSample(Distribution* d, double us, std::uint64_t n) {
  if (n == 0) {
    d->min_us = d->max_us = us;
  }
  d->min_us = std::min(d->min_us, us);
  d->max_us = std::max(d->max_us, us);
  d->mean_us += (us - d->mean_us) / static_cast<double>(n + 1);
  const auto bin = static_cast<std::size_t>(std::max(0.0, std::floor(us)));
  ++d->bins[std::min(bin, d->bins.size() - 1)];
}

LoopRows ReadRows(const fs::path& tsv) {
  std::ifstream in(tsv);
  if (!in) throw std::runtime_error("cannot read " + tsv.string());
  std::string line;
  std::getline(in, line);
  if (line.rfind("# ", 0) != 0) throw std::runtime_error("no header line in " + tsv.string());
  std::vector<std::string> names;
  {
    std::istringstream header(line.substr(2));
    for (std::string name; header >> name;) names.push_back(name);  // tab-separated
  }
  auto column = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw std::runtime_error("no column " + name + " in " + tsv.string());
    return static_cast<std::size_t>(it - names.begin());
  };
  const std::size_t c_cycle = column("cycle"), c_wake = column("wake_latency_us"),
                    c_compute = column("compute_us"), c_overrun = column("overrun"),
                    c_missed = column("missed_periods"), c_t = column("t_s");
  LoopRows r;
  r.wake.bins.assign(kBins, 0);
  r.compute.bins.assign(kBins, 0);
  std::vector<std::string> f;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    f.clear();
    std::size_t begin = 0;
    while (true) {
      const std::size_t tab = line.find('\t', begin);
      f.emplace_back(line.substr(begin, tab - begin));
      if (tab == std::string::npos) break;
      begin = tab + 1;
    }
    if (f.size() != names.size()) continue;  // a row cut short (should not happen once stopped)
    const auto cycle = static_cast<std::uint64_t>(std::stoull(f[c_cycle]));
    if (r.rows == 0) r.first_cycle = cycle;
    r.last_cycle = cycle;
    AddSample(&r.wake, std::stod(f[c_wake]), r.rows);
    AddSample(&r.compute, std::stod(f[c_compute]), r.rows);
    if (std::stod(f[c_overrun]) != 0.0) {
      ++r.overruns;
      if (r.overrun_rows.size() < 20) {
        r.overrun_rows.push_back(
            fmt::format("cycle {} at t = {:.3f} s: woke {:.0f} µs late, worked {:.1f} µs", cycle,
                        std::stod(f[c_t]), std::stod(f[c_wake]), std::stod(f[c_compute])));
      }
    }
    const auto missed = static_cast<std::uint64_t>(std::stod(f[c_missed]));
    r.missed_periods += missed;
    r.cycles_with_missed += missed > 0 ? 1 : 0;
    ++r.rows;
  }
  return r;
}

double Exact(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto rank =
      static_cast<std::size_t>(std::max(1.0, std::ceil(q * static_cast<double>(v.size()))));
  return v[std::min(rank, v.size()) - 1];
}

void PrintDistributionRow(const std::string& name, const Distribution& d) {
  fmt::print("{:<26} {:>9} {:>7.1f} {:>7.1f}", name, d.count(), d.min_us, d.mean_us);
  for (double q : kQuantiles) fmt::print(" {:>7.0f}", d.Percentile(q));
  fmt::print(" {:>8.1f}\n", d.max_us);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "cubreachd under load (sim at 1 kHz, rendering, logging, recording, status at 100 Hz) beside "
      "cyclictest"};
  int duration_s = 600;
  std::string config_file = CUBREACH_DAEMON_BENCH_CONFIG;
  std::string cubreachd = CUBREACH_CUBREACHD;
  std::string out_dir;
  double status_hz = 100.0;
  bool sequential = false;
  app.add_option("-d,--duration", duration_s,
                 "Seconds measured (recording, status client, cyclictest)")
      ->check(CLI::Range(5, 86400))
      ->capture_default_str();
  app.add_option("--config", config_file,
                 "cubreachd config (its socket, recording dir and log file relative)")
      ->capture_default_str();
  app.add_option("--cubreachd", cubreachd, "The cubreachd executable")->capture_default_str();
  app.add_option("--out", out_dir, "Run folder (default /tmp/cubreach-daemon-bench-UTCTIME)");
  app.add_option("--status-hz", status_hz, "Rate of the status requests")
      ->check(CLI::Range(1.0, 10000.0))
      ->capture_default_str();
  app.add_flag("--sequential", sequential,
               "Run cyclictest after the daemon's run instead of beside it");
  CLI11_PARSE(app, argc, argv);

  try {
    cubreach::app::RegisterBackends();
    const fs::path config_path = fs::absolute(config_file);
    const cubreach::app::DaemonConfig config = cubreach::app::LoadDaemonConfig(config_path);
    const fs::path run_dir = fs::absolute(
        out_dir.empty() ? "/tmp/cubreach-daemon-bench-" + UtcNow("%Y%m%d-%H%M%S") : out_dir);
    fs::create_directories(run_dir);
    const fs::path socket = config.control.socket.is_absolute() ? config.control.socket
                                                                : run_dir / config.control.socket;
    const fs::path recordings =
        config.recording.dir.is_absolute() ? config.recording.dir : run_dir / config.recording.dir;
    fs::create_directories(recordings);
    const int interval_us = static_cast<int>(std::lround(config.loop.period_s * 1e6));

    fmt::print("daemon_bench: {} s, started {} UTC, run folder {}\n", duration_s,
               UtcNow("%Y-%m-%d %H:%M:%S"), run_dir.string());
    fmt::print("config: {} (backend {}, period {} µs, realtime.priority {}, cpu_affinity [{}])\n",
               config_path.string(), config.robot.backend, interval_us, config.realtime.priority,
               fmt::join(config.realtime.cpu_affinity, ","));
    fmt::print("load before: {}\n", ReadFirstLine("/proc/loadavg"));
    std::fflush(stdout);

    const pid_t daemon = StartDaemon(cubreachd, config_path, run_dir);
    // Up once the loop runs (status answers with a few cycles).
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (true) {
      int wstatus = 0;
      if (waitpid(daemon, &wstatus, WNOHANG) == daemon) {
        throw std::runtime_error(
            fmt::format("cubreachd exited at start (status {}); see {}/cubreachd.out and the log",
                        wstatus, run_dir.string()));
      }
      try {
        const json reply = Request(socket, {{"id", 1}, {"command", "status"}});
        if (reply.value("ok", false) && reply["result"]["loop"].value("cycles", 0) >= 100) break;
      } catch (const std::exception&) {
      }
      if (std::chrono::steady_clock::now() > give_up)
        throw std::runtime_error("cubreachd did not come up within 60 s");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const json hold = RequireOk(Request(socket, {{"id", 2}, {"command", "hold"}}), "hold");
    const json started = RequireOk(
        Request(socket, {{"id", 3}, {"command", "record"}, {"action", "start"}, {"dir", "bench"}}),
        "record start");

    // The loop's thread decides cyclictest's policy: the same priority and CPUs when the loop
    // got SCHED_FIFO, SCHED_OTHER when it did not (no privilege).
    std::vector<ThreadInfo> threads = ReadThreads(daemon);
    std::string loop_policy = "unknown";
    for (const auto& t : threads) {
      if (t.name == "cubreachd-rt") loop_policy = t.policy;
    }
    cubreach::bench::CyclictestOptions cyclictest;
    cyclictest.seconds = duration_s;
    cyclictest.interval_us = interval_us;
    cyclictest.priority = loop_policy.rfind("SCHED_FIFO", 0) == 0 ? config.realtime.priority : 0;
    cyclictest.bins = kBins;
    cyclictest.cpus = config.realtime.cpu_affinity;

    LoadSampler load;
    cubreach::bench::CyclictestResult theirs;
    std::string cyclictest_error;
    auto run_cyclictest = [&] {
      try {
        theirs = cubreach::bench::RunCyclictest(cyclictest);
      } catch (const std::exception& e) {
        cyclictest_error = e.what();
      }
    };
    std::thread beside;
    if (!sequential) beside = std::thread(run_cyclictest);
    std::vector<ThreadInfo> threads_mid;
    std::thread sampler([&] {  // the threads as they run, half-way
      std::this_thread::sleep_for(std::chrono::seconds(duration_s / 2));
      threads_mid = ReadThreads(daemon);
    });
    const StatusClientResult client =
        RunStatusClient(socket, static_cast<std::int64_t>(std::llround(1e9 / status_hz)),
                        static_cast<std::int64_t>(duration_s) * 1'000'000'000);
    sampler.join();
    const json stopped = RequireOk(
        Request(socket, {{"id", 4}, {"command", "record"}, {"action", "stop"}}), "record stop");
    const json final_status =
        RequireOk(Request(socket, {{"id", 5}, {"command", "status"}}), "status");
    threads = ReadThreads(daemon);
    if (beside.joinable()) beside.join();
    kill(daemon, SIGTERM);
    int wstatus = 0;
    waitpid(daemon, &wstatus, 0);
    const int daemon_exit = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : -1;
    load.Stop();
    if (sequential) run_cyclictest();
    if (!cyclictest_error.empty()) throw std::runtime_error(cyclictest_error);

    fs::path recording_dir = stopped.value("dir", std::string());
    if (recording_dir.is_relative()) recording_dir = run_dir / recording_dir;  // the daemon's cwd
    const LoopRows rows = ReadRows(recording_dir / "data" / "cycles.tsv");

    // ----- the report -----
    fmt::print("\nran: cubreachd ({}), exit status {} after SIGTERM\n", cubreachd, daemon_exit);
    fmt::print("     state {} after `hold` (cycle {}); loop thread cubreachd-rt: {}\n",
               hold.value("state", "?"), hold.value("cycle", 0), loop_policy);
    fmt::print("     recording {} (active at start: {}; rows of cycles {} to {})\n",
               recording_dir.string(), started.value("active", false), rows.first_cycle,
               rows.last_cycle);
    fmt::print("anchor: {} ({}, {})\n", theirs.command_line,
               sequential ? "after the daemon's run" : "beside the daemon, the same seconds",
               cyclictest.priority > 0 ? fmt::format("SCHED_FIFO {}", cyclictest.priority)
                                       : std::string("SCHED_OTHER"));
    if (cyclictest.priority == 0) {
      fmt::print(
          "NOTE: no real-time privilege (the loop got {}): both ran SCHED_OTHER, so the figures "
          "show the\n"
          "      normal scheduler under this load, not what SCHED_FIFO would give\n",
          loop_policy);
    }
    fmt::print("load: {}\n", load.Summary());
    fmt::print("      /proc/loadavg at the end: {}\n\n", ReadFirstLine("/proc/loadavg"));

    fmt::print("wake-up latency [µs]      {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}\n",
               "samples", "min", "mean", "p50", "p90", "p99", "p99.9", "max");
    PrintDistributionRow("cubreachd loop (recording)", rows.wake);
    PrintDistributionRow("cyclictest", theirs.latency);
    fmt::print("{:<26} {:>9} {:>7} {:>7.2f}", "ratio cubreachd/cyclictest", "", "",
               rows.wake.mean_us / std::max(1.0, theirs.latency.mean_us));
    for (double q : kQuantiles) {
      fmt::print(" {:>7.2f}",
                 rows.wake.Percentile(q) / std::max(1.0, theirs.latency.Percentile(q)));
    }
    fmt::print(" {:>8.2f}\n", rows.wake.max_us / std::max(1.0, theirs.latency.max_us));
    PrintDistributionRow("cubreachd compute_us", rows.compute);
    // A wake-up a whole period late is an overrun of the daemon's loop: how often each saw one.
    auto at_least = [](const Distribution& d, std::size_t us) {
      std::uint64_t n = 0;
      for (std::size_t i = std::min(us, d.bins.size()); i < d.bins.size(); ++i) n += d.bins[i];
      return n;
    };
    const auto period_us = static_cast<std::size_t>(interval_us);
    fmt::print("woke >= 1 period ({} µs) late: cubreachd {}, cyclictest {}; >= 500 µs: {}, {}\n",
               interval_us, at_least(rows.wake, period_us), at_least(theirs.latency, period_us),
               at_least(rows.wake, period_us / 2), at_least(theirs.latency, period_us / 2));
    fmt::print(
        "(percentiles: upper edge of the 1 µs bin, the same rule for both; cyclictest's overflow "
        "bin is >= {} µs)\n\n",
        kBins - 1);

    fmt::print("loop (recorded cycles): {} rows, {} overruns, {} missed periods (in {} cycles)\n",
               rows.rows, rows.overruns, rows.missed_periods, rows.cycles_with_missed);
    for (const std::string& o : rows.overrun_rows) fmt::print("  overrun: {}\n", o);
    const json& loop = final_status["loop"];
    fmt::print(
        "loop (status, whole life of the daemon, {} cycles): {} overruns, {} missed periods, wake "
        "p50/p99/max {}/{}/{} µs\n",
        loop.value("cycles", 0), loop.value("overruns", 0), loop.value("missed_periods", 0),
        loop["wake_latency_us"].value("p50", 0.0), loop["wake_latency_us"].value("p99", 0.0),
        loop["wake_latency_us"].value("max", 0.0));
    fmt::print("recording: {} rows written, {} dropped, complete {}\n",
               stopped.value("records_written", 0), stopped.value("records_dropped", 0),
               stopped.value("complete", false));
    fmt::print(
        "state at the end: {}, fault {}\n", final_status.value("state", "?"),
        final_status["fault"].is_null() ? std::string("none") : final_status["fault"].dump());

    fmt::print(
        "\nstatus client: one connection, `status` at {} Hz for {} s: {} sent, {} answered, {} "
        "errors, {} ticks late{}\n",
        status_hz, duration_s, client.sent, client.answered, client.errors, client.late_ticks,
        client.failure.empty() ? "" : " — stopped: " + client.failure);
    fmt::print("  round trip [µs]: p50 {:.0f}, p90 {:.0f}, p99 {:.0f}, p99.9 {:.0f}, max {:.0f}\n",
               Exact(client.rtt_us, 0.5), Exact(client.rtt_us, 0.9), Exact(client.rtt_us, 0.99),
               Exact(client.rtt_us, 0.999), Exact(client.rtt_us, 1.0));

    fmt::print("\ncubreachd's threads (half-way; CPU time over the daemon's life at the end):\n");
    std::map<int, double> cpu_at_end;
    for (const auto& t : threads) cpu_at_end[t.tid] = t.cpu_s;
    for (const auto& t : threads_mid.empty() ? threads : threads_mid) {
      fmt::print("  {:>7} {:<16} {:<14} {:>8.1f} s CPU\n", t.tid, t.name, t.policy,
                 cpu_at_end.count(t.tid) ? cpu_at_end[t.tid] : t.cpu_s);
    }
    fmt::print(
        "  (cubreachd-rt the loop; sim-step the ODE world paced to the wall clock; sim-render the "
        "eyes at the\n"
        "   scenario's camera rate, rasterised by Mesa's llvmpipe-N threads; cubreachd-ctl the "
        "control socket;\n"
        "   rec-writer the recorder; cubreachd-sig signals; the unnamed 'cubreachd' are, by "
        "creation order, the\n"
        "   main thread, spdlog's logger and Mesa's; cubreachd-vis the vision thread when the "
        "config has vision)\n");
    fmt::print("\nrun folder: {} (cubreachd.log, the recording)\n", run_dir.string());
    return 0;
  } catch (const std::exception& e) {
    fmt::print(stderr, "daemon_bench: {}\n", e.what());
    return 1;
  }
}
