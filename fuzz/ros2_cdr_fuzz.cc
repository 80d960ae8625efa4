// Fuzzes the CDR decoders (ros2/cdr.h). Input: 1 byte choosing the message type, then the
// payload. Properties: Decode returns or throws CdrError, never reads outside the payload (the
// sanitizers would report it) nor allocates beyond what the payload can hold; what decodes
// re-encodes to bytes that decode and re-encode to the same bytes (compared as bytes, so that
// NaN values compare too).

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "ros2/cdr.h"

namespace {

template <class T>
void Check(std::span<const std::uint8_t> payload) {
  using cubreach::ros2::Decode;
  using cubreach::ros2::Encode;
  try {
    const std::vector<std::uint8_t> once = Encode(Decode<T>(payload));
    const std::vector<std::uint8_t> twice = Encode(Decode<T>(once));
    if (once != twice) std::abort();
  } catch (const cubreach::ros2::CdrError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::ros2;
  if (size < 1) return 0;
  const std::span<const std::uint8_t> payload(data + 1, size - 1);
  switch (data[0] % 8) {
    case 0:
      Check<JointState>(payload);
      break;
    case 1:
      Check<PointStamped>(payload);
      break;
    case 2:
      Check<Image>(payload);
      break;
    case 3:
      Check<String>(payload);
      break;
    case 4:
      Check<JointTrajectory>(payload);
      break;
    case 5:
      Check<Float64MultiArray>(payload);
      break;
    case 6:
      Check<Header>(payload);
      break;
    default:
      Check<Time>(payload);
      break;
  }
  return 0;
}
