// Fuzzes candump log-line parsing: any text. A line that parses formats back to a line that
// parses to the same frame (and interface).

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "drivers/socketcan/candump_log.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::socketcan;
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  std::string error;
  const auto parsed = ParseCandumpLine(line, &error);
  if (!parsed) {
    if (error.empty()) std::abort();
    return 0;
  }
  const std::string again = FormatCandumpLine(parsed->frame, parsed->iface);
  const auto reparsed = ParseCandumpLine(again, &error);
  if (!reparsed || reparsed->iface != parsed->iface ||
      !SameContents(reparsed->frame, parsed->frame) ||
      reparsed->frame.stamp_ns / 1000 != parsed->frame.stamp_ns / 1000) {
    std::abort();
  }
  return 0;
}
