#pragma once

/// @file
/// Polling a running cubreachd's `status` over its control socket, for the process tests.

#include <chrono>
#include <exception>
#include <filesystem>
#include <functional>
#include <thread>

#include <nlohmann/json.hpp>

#include "apps/cubreachd/control_socket.h"

namespace cubreach::test_support {

/// Asks `status` every 100 ms until `done(result)` holds or `timeout` passes; returns the last
/// result (null when the daemon never answered: not listening yet).
inline nlohmann::json StatusUntil(const std::filesystem::path& socket, std::chrono::seconds timeout,
                                  const std::function<bool(const nlohmann::json&)>& done) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  nlohmann::json result;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      const nlohmann::json reply = nlohmann::json::parse(
          daemon::SendRequest(socket, R"({"id":1,"command":"status"})", 10000));
      if (reply.value("ok", false)) {
        result = reply["result"];
        if (done(result)) return result;
      }
    } catch (const std::exception&) {
      // not listening yet
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return result;
}

}  // namespace cubreach::test_support
