// Fuzzes the control protocol's request parser: any bytes must parse or yield a
// ProtocolError; a reply built from either must serialise.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "apps/cubreachd/protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cubreach::daemon;
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  const auto parsed = ParseRequest(line);
  nlohmann::json reply;
  if (const auto* error = std::get_if<ProtocolError>(&parsed)) {
    reply = ErrorReply(error->id, error->message);
  } else {
    const Request& request = std::get<Request>(parsed);
    reply = OkReply(request.id, FormatRequest(request));
    // What we format must parse back to the same command.
    const auto again = ParseRequest(FormatRequest(request));
    if (!std::holds_alternative<Request>(again) || std::get<Request>(again).command != request.command) {
      __builtin_trap();
    }
  }
  (void)reply.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return 0;
}
