#pragma once

/// @file
/// What the tests read back from the ROS 2 side with tools the daemon does not share: the
/// independent subscriber's JSON lines (tests/dds/ros_listener) and an MCAP file's messages
/// decoded by tools we did not write (tests/ros2/node/dump_mcap.cjs, npm packages cached by
/// scripts/install-node-deps.sh).

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/support/build_paths.h"
#include "tests/support/dds_loopback.h"
#include "tests/support/process.h"

namespace cubreach::test_support {

/// One JSON value per non-empty line of `text`.
inline std::vector<nlohmann::json> JsonLines(const std::string& text) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(nlohmann::json::parse(line));
  }
  return lines;
}

/// ros_listener's command line to take `count` samples of `topic` (`type`: joint_states,
/// string or point), or as many as come within `timeout_s`.
inline std::vector<std::string> RosListenerArgs(int domain, const std::string& topic,
                                                const std::string& type, int count,
                                                double timeout_s) {
  return {RosListenerExe().string(),
          "--domain",
          std::to_string(domain),
          "--topic",
          topic,
          "--type",
          type,
          "--count",
          std::to_string(count),
          "--timeout-s",
          std::to_string(timeout_s)};
}

/// RosListenerArgs started on loopback and left running; its output at `output_base`.out.
inline std::unique_ptr<Process> StartRosListener(int domain, const std::string& topic,
                                                 const std::string& type, int count,
                                                 double timeout_s,
                                                 const std::filesystem::path& output_base) {
  return std::make_unique<Process>(RosListenerArgs(domain, topic, type, count, timeout_s),
                                   output_base, DdsLoopbackEnv());
}

/// The messages of MCAP `file` as JSON lines (dump_mcap.cjs: topic, schema, sequence, times,
/// message); `work` is where the tools' output goes. A failure of either tool fails the test.
inline std::vector<nlohmann::json> DumpMcap(const std::filesystem::path& file,
                                            const std::filesystem::path& work) {
  std::string modules, err;
  const std::string source = CUBREACH_SOURCE_DIR;
  EXPECT_EQ(Run({"/bin/bash", source + "/scripts/install-node-deps.sh"}, work / "node-deps",
                &modules, &err),
            0)
      << err;
  while (!modules.empty() && modules.back() == '\n') modules.pop_back();
  std::string out;
  EXPECT_EQ(Run({"/usr/bin/env", "node", source + "/tests/ros2/node/dump_mcap.cjs", file.string()},
                work / "dump-mcap", &out, &err, {{"NODE_PATH", modules}}),
            0)
      << err;
  return JsonLines(out);
}

}  // namespace cubreach::test_support
