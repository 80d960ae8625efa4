// Fuzzes the emulated board firmware: a sequence of random frames (11 bytes each: 2 bytes
// identifier, 1 byte length code, 8 data bytes), each followed by one control tick with the
// measured position following the board's set-point. Properties: no crash or sanitizer
// report, and the set-point stays within the axis limits the board holds.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "drivers/icub_can/virtual_board.h"

namespace {
class Null final : public cubreach::icub_can::FrameSink {
 public:
  void Emit(const cubreach::icub_can::Frame& f) override {
    if (cubreach::icub_can::Decode(f).error != cubreach::icub_can::DecodeError::kNone) std::abort();
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::icub_can;
  JointConfig j0, j1;
  j0.name = "a";
  j0.encoder = -11.38;
  j0.zero_deg = -180;
  j0.min_deg = -95.5;
  j0.max_deg = 10;
  j1.name = "b";
  j1.encoder = 978.46;
  j1.min_deg = -20;
  j1.max_deg = 40;
  VirtualBoard board(1 + (size % 14), size % 2 == 0 ? BoardType::kMc4 : BoardType::kBll, {&j0, &j1});
  Null sink;
  std::array<std::int32_t, 2> measured{0, 0};
  for (std::size_t at = 0; at + 11 <= size; at += 11) {
    Frame f;
    f.id = static_cast<std::uint32_t>(data[at] | (data[at + 1] << 8)) & 0x7FF;
    f.len = data[at + 2] % 9;
    std::memcpy(f.data.data(), data + at + 3, 8);
    board.Receive(f, &sink);
    board.Tick(measured, {0.0, 0.0}, &sink);
    for (int a = 0; a < 2; ++a) {
      const double d = board.desired(a);
      const auto [lo, hi] = board.limits(a);
      if (board.active(a) && lo <= hi && (d < lo || d > hi)) std::abort();
      measured[a] = static_cast<std::int32_t>(d);
    }
  }
  return 0;
}
