// Fuzzes the iCub CAN frame decoder with any identifier (flags included), length code and
// payload. Input: 4 bytes identifier (little-endian), 1 byte length code (any value, also
// above 8), up to 8 data bytes. Properties: Decode never crashes or trips a sanitizer;
// Describe works on every frame; a frame that decodes re-encodes to the same identifier and
// length, and that encoding decodes to the same message. (Bytes the layout reserves — CURRENT
// 4..7, the GET_CONTROL_MODE reply's byte 2, OVERFLOW's payload — are ignored on decoding and
// written as the firmware writes them, so the bytes themselves may differ there.)

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "drivers/icub_can/codec.h"
#include "drivers/icub_can/describe.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::icub_can;
  if (size < 5) return 0;
  Frame f;
  std::uint32_t id = 0;
  std::memcpy(&id, data, 4);
  f.id = id;
  f.len = data[4];
  const std::size_t n = size - 5 < 8 ? size - 5 : 8;
  std::memcpy(f.data.data(), data + 5, n);
  const Decoded d = Decode(f);
  (void)Describe(f);
  if (d.ok()) {
    const Frame again = Encode(d.message);
    const bool any_length = std::holds_alternative<OverflowBroadcast>(d.message);
    if (again.id != f.id || (!any_length && again.len != f.len)) std::abort();
    const Decoded back = Decode(again);
    if (!back.ok() || back.message != d.message) std::abort();
  }
  return 0;
}
