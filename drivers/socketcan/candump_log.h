#pragma once

/// @file
/// candump's log format, one frame per line: `(1436509052.249713) vcan0 044#2A366C2BBA`
/// (`candump -L`, read by `canplayer` and `log2asc`). Standard IDs have 3 hex digits, extended
/// and error frames 8; a remote frame reads `123#R`. Formatting and parsing follow can-utils'
/// lib.c (sprint_canframe / parse_canframe) for classic frames.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/socketcan/frame.h"

namespace cubreach::socketcan {

/// Longest line FormatCandumpLine writes, without the newline: "(" 20 ")" " " iface " "
/// 8 "#" 16.
inline constexpr std::size_t kMaxCandumpLine = 64;

/// Writes the log line for `frame` (stamped frame.stamp_ns, CLOCK_REALTIME) seen on `iface`
/// into `out` (≥ kMaxCandumpLine + 1 bytes, NUL-terminated, no newline); returns its length.
/// Does not allocate. `iface` longer than 15 characters is cut.
std::size_t FormatCandumpLine(const Frame& frame, std::string_view iface, char* out);
std::string FormatCandumpLine(const Frame& frame, std::string_view iface);

struct LoggedFrame {
  Frame frame;  ///< stamp_ns from the line's timestamp
  std::string iface;
};

/// Parses one line; on failure returns nullopt and sets `*error` ("column 14: expected '#'").
std::optional<LoggedFrame> ParseCandumpLine(std::string_view line, std::string* error);

/// Reads a whole log; blank lines and lines starting with '#' are skipped. Throws
/// std::runtime_error naming file:line:column on the first bad line or an unreadable file.
std::vector<LoggedFrame> ReadCandumpLog(const std::filesystem::path& file);

}  // namespace cubreach::socketcan
