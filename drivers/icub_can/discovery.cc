#include "drivers/icub_can/discovery.h"

#include <algorithm>
#include <array>

#include "rt/clock.h"

namespace cubreach::icub_can {

std::vector<BootloaderReply> Discover(socketcan::Bus* bus, double timeout_s) {
  std::vector<BootloaderReply> replies;
  bus->Send(Encode(BootloaderQuery{kHostAddress, kBroadcastAddress}));
  const std::int64_t deadline = rt::MonotonicNanos() + static_cast<std::int64_t>(timeout_s * 1e9);
  std::array<Frame, 64> batch;
  while (true) {
    bus->Flush();
    const std::size_t n = bus->Receive(batch);
    for (std::size_t i = 0; i < n; ++i) {
      const Decoded d = Decode(batch[i]);
      if (const auto* r = std::get_if<BootloaderReply>(&d.message)) {
        if (r->to != kHostAddress) continue;
        const bool seen = std::any_of(replies.begin(), replies.end(),
                                      [&](const BootloaderReply& x) { return x.from == r->from; });
        if (!seen) replies.push_back(*r);
      }
    }
    const std::int64_t left = deadline - rt::MonotonicNanos();
    if (left <= 0) break;
    if (n == 0) bus->WaitReadable(std::min<std::int64_t>(left, 5'000'000));
  }
  std::sort(replies.begin(), replies.end(),
            [](const BootloaderReply& a, const BootloaderReply& b) { return a.from < b.from; });
  return replies;
}

}  // namespace cubreach::icub_can
