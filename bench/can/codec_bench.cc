// bench/can_codec_bench: encode and decode time per frame of the iCub CAN codec, beside the
// time the same frame occupies a 1 Mbit/s bus (its anchor: the codec must be negligible next
// to the wire) and beside a plain 16-byte copy of the frame (the floor of any codec), all from
// the same run. Prints ns per frame and the ratios.

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "drivers/icub_can/bus_load.h"
#include "drivers/icub_can/codec.h"

namespace {

using cubreach::icub_can::Message;
using Clock = std::chrono::steady_clock;

template <typename F>
double NanosPerCall(F f, int calls) {
  // Best of 5 rounds: the machine is shared, the minimum is the least disturbed.
  double best = 1e30;
  for (int round = 0; round < 5; ++round) {
    const auto t0 = Clock::now();
    for (int i = 0; i < calls; ++i) f(i);
    const double ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / calls;
    if (ns < best) best = ns;
  }
  return best;
}

}  // namespace

int main() {
  namespace ic = cubreach::icub_can;
  const std::vector<std::pair<const char*, Message>> messages = {
      {"SET_COMMAND_POSITION", ic::SetCommandPosition{{1, 1}, 123456}},
      {"POSITION_MOVE", ic::PositionMove{{2, 0}, -63600, 65}},
      {"SET_CONTROL_MODE", ic::SetControlMode{{3, 1}, ic::mode::kDirect}},
      {"POSITION broadcast", ic::PositionBroadcast{1, {2048, -63600}}},
      {"STATUS broadcast", ic::StatusBroadcast{3, {0, 8}, {1, 0xA0}, 0, 0, 0, 0}},
      {"firmware reply", ic::FirmwareVersionReply{{1, 0}, 3, 1, 0x57, 42, 1, 6, true}},
  };
  constexpr int kCalls = 2'000'000;
  const double wire_ns = ic::kWorstCaseBitsPerFrame / ic::kBitrate * 1e9;
  volatile std::uint32_t sink = 0;

  // The floor: copying a frame's 16 bytes (a kernel struct can_frame).
  unsigned char src[16] = {}, dst[16];
  const double copy_ns = NanosPerCall(
      [&](int i) {
        src[8] = static_cast<std::uint8_t>(i);
        std::memcpy(dst, src, 16);
        sink = sink + dst[8];
      },
      kCalls);

  std::printf("iCub CAN codec, ns per frame (best of 5 x %d calls)\n", kCalls);
  std::printf("%-22s %10s %10s %14s %14s %16s\n", "message", "encode", "decode", "16-byte copy",
              "decode/copy", "wire/decode");
  double worst_decode = 0;
  for (const auto& [name, message] : messages) {
    const double enc = NanosPerCall(
        [&](int i) {
          Message m = message;
          if (auto* p = std::get_if<ic::PositionBroadcast>(&m)) p->position_ticks[0] = i;
          const auto f = ic::Encode(m);
          sink = sink + f.data[1];
        },
        kCalls);
    const auto frame = ic::Encode(message);
    const double dec = NanosPerCall(
        [&](int i) {
          auto f = frame;
          f.data[2] = static_cast<std::uint8_t>(i);
          const ic::Decoded d = ic::Decode(f);
          sink = sink + static_cast<std::uint32_t>(d.message.index());
        },
        kCalls);
    worst_decode = std::max(worst_decode, dec);
    std::printf("%-22s %10.1f %10.1f %14.1f %14.1f %16.0f\n", name, enc, dec, copy_ns, dec / copy_ns,
                wire_ns / dec);
  }
  std::printf("\nanchor: a worst-case 8-byte frame occupies a 1 Mbit/s bus for %.0f ns; the slowest "
              "decode takes %.1f ns, %.0fx less.\n",
              wire_ns, worst_decode, wire_ns / worst_decode);
  std::printf("(figures from a shared machine; re-run on a quiet one for the record)\n");
  return sink == 0xFFFFFFFF ? 1 : 0;
}
