#include "bench/rt/cyclictest.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "rt/timing_stats.h"

extern char** environ;

namespace cubreach::bench {

std::uint64_t Distribution::count() const {
  std::uint64_t n = 0;
  for (auto b : bins) n += b;
  return n;
}

double Distribution::Percentile(double q) const {
  return rt::HistogramPercentile(bins, q);
}

CyclictestResult RunCyclictest(const CyclictestOptions& options) {
  const std::size_t bins = options.bins;
  const std::string out_path = fmt::format("/tmp/cubreach-cyclictest-{}.txt", ::getpid());
  std::vector<std::string> args = {"cyclictest", "-q", "-m",
                                   "-t",         "1",  fmt::format("-p{}", options.priority)};
  // -p sets SCHED_FIFO, and a priority of 0 makes cyclictest default to FIFO 2: the policy
  // must come after it.
  if (options.priority == 0) args.push_back("--policy=other");
  args.push_back(fmt::format("-i{}", options.interval_us));
  args.push_back(fmt::format("-D{}", options.seconds));
  args.push_back(fmt::format("-h{}", bins - 1));
  if (!options.cpus.empty()) args.push_back(fmt::format("-a{}", fmt::join(options.cpus, ",")));
  CyclictestResult result;
  result.command_line = fmt::format("{}", fmt::join(args, " "));
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "cyclictest", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) {
    throw std::runtime_error(
        "cannot run cyclictest: install Debian's rt-tests (scripts/install-deps.sh)");
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error(
        fmt::format("cyclictest failed (status {}); see {}", status, out_path));
  }

  Distribution& d = result.latency;
  d.bins.assign(bins, 0);
  std::ifstream in(out_path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] != '#') {
      unsigned long long bin = 0, count = 0;
      if (std::sscanf(line.c_str(), "%llu %llu", &bin, &count) == 2 && bin < bins - 1)
        d.bins[bin] = count;
      continue;
    }
    unsigned long long value = 0;
    if (std::sscanf(line.c_str(), "# Min Latencies: %llu", &value) == 1)
      d.min_us = static_cast<double>(value);
    if (std::sscanf(line.c_str(), "# Avg Latencies: %llu", &value) == 1)
      d.mean_us = static_cast<double>(value);
    if (std::sscanf(line.c_str(), "# Max Latencies: %llu", &value) == 1)
      d.max_us = static_cast<double>(value);
    if (std::sscanf(line.c_str(), "# Histogram Overflows: %llu", &value) == 1)
      d.bins.back() = value;
  }
  std::remove(out_path.c_str());
  return result;
}

}  // namespace cubreach::bench
