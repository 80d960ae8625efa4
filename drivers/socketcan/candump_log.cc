#include "drivers/socketcan/candump_log.h"

#include <cstring>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>

namespace cubreach::socketcan {

namespace {

constexpr char kHex[] = "0123456789ABCDEF";

char* PutHex(char* p, std::uint32_t value, int digits) {
  for (int i = digits - 1; i >= 0; --i) *p++ = kHex[(value >> (4 * i)) & 0xF];
  return p;
}

char* PutDecimal(char* p, std::uint64_t value, int min_digits) {
  char tmp[24];
  int n = 0;
  do {
    tmp[n++] = static_cast<char>('0' + value % 10);
    value /= 10;
  } while (value != 0);
  while (n < min_digits) tmp[n++] = '0';
  while (n > 0) *p++ = tmp[--n];
  return p;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::size_t FormatCandumpLine(const Frame& frame, std::string_view iface, char* out) {
  char* p = out;
  std::int64_t stamp = frame.stamp_ns < 0 ? 0 : frame.stamp_ns;
  *p++ = '(';
  p = PutDecimal(p, static_cast<std::uint64_t>(stamp / 1'000'000'000), 10);
  *p++ = '.';
  p = PutDecimal(p, static_cast<std::uint64_t>((stamp % 1'000'000'000) / 1000), 6);
  *p++ = ')';
  *p++ = ' ';
  const std::size_t n = iface.size() < 15 ? iface.size() : 15;
  std::memcpy(p, iface.data(), n);
  p += n;
  *p++ = ' ';
  if (frame.error()) {
    p = PutHex(p, frame.id & (kExtendedIdMask | kErrorFlag), 8);
  } else if (frame.extended()) {
    p = PutHex(p, frame.id & kExtendedIdMask, 8);
  } else {
    p = PutHex(p, frame.id & kStandardIdMask, 3);
  }
  *p++ = '#';
  if (frame.remote()) {
    *p++ = 'R';
    if (frame.len > 0) *p++ = static_cast<char>('0' + (frame.len > 8 ? 8 : frame.len));
  } else {
    const std::uint8_t len = frame.len > kMaxDataLength ? kMaxDataLength : frame.len;
    for (std::uint8_t i = 0; i < len; ++i) p = PutHex(p, frame.data[i], 2);
  }
  *p = '\0';
  return static_cast<std::size_t>(p - out);
}

std::string FormatCandumpLine(const Frame& frame, std::string_view iface) {
  char buffer[kMaxCandumpLine + 1];
  const std::size_t n = FormatCandumpLine(frame, iface, buffer);
  return std::string(buffer, n);
}

std::optional<LoggedFrame> ParseCandumpLine(std::string_view line, std::string* error) {
  auto fail = [&](std::size_t column, const std::string& what) -> std::optional<LoggedFrame> {
    if (error != nullptr) *error = fmt::format("column {}: {}", column + 1, what);
    return std::nullopt;
  };
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n' || line.back() == ' ')) {
    line.remove_suffix(1);
  }
  std::size_t i = 0;
  if (i >= line.size() || line[i] != '(') return fail(i, "expected '(' opening the timestamp");
  ++i;
  std::uint64_t seconds = 0;
  std::size_t digits = 0;
  while (i < line.size() && line[i] >= '0' && line[i] <= '9') {
    if (++digits > 12) return fail(i, "timestamp seconds too long");
    seconds = seconds * 10 + static_cast<std::uint64_t>(line[i++] - '0');
  }
  if (digits == 0) return fail(i, "expected the timestamp's seconds");
  // Nanoseconds since 1970 must fit in 64 bits (until the year 2262).
  if (seconds > 9'223'372'035ULL) return fail(i - digits, "timestamp beyond the year 2262");
  if (i >= line.size() || line[i] != '.') return fail(i, "expected '.' in the timestamp");
  ++i;
  std::uint64_t fraction = 0;
  std::size_t fraction_digits = 0;
  while (i < line.size() && line[i] >= '0' && line[i] <= '9') {
    if (fraction_digits < 9) {
      fraction = fraction * 10 + static_cast<std::uint64_t>(line[i] - '0');
      ++fraction_digits;
    }
    ++i;
  }
  if (fraction_digits == 0) return fail(i, "expected the timestamp's fraction");
  while (fraction_digits < 9) {
    fraction *= 10;
    ++fraction_digits;
  }
  if (i >= line.size() || line[i] != ')') return fail(i, "expected ')' closing the timestamp");
  ++i;
  if (i >= line.size() || line[i] != ' ') return fail(i, "expected a space before the interface");
  ++i;
  const std::size_t iface_start = i;
  while (i < line.size() && line[i] != ' ') ++i;
  if (i == iface_start) return fail(i, "expected the interface name");
  if (i - iface_start > 15) return fail(iface_start, "interface name longer than 15 characters");
  LoggedFrame out;
  out.iface = std::string(line.substr(iface_start, i - iface_start));
  if (i >= line.size()) return fail(i, "expected a space and the frame after the interface");
  ++i;
  const std::size_t id_start = i;
  while (i < line.size() && line[i] != '#') ++i;
  const std::size_t id_digits = i - id_start;
  if (i >= line.size()) return fail(i, "expected '#' after the identifier");
  if (id_digits != 3 && id_digits != 8) {
    return fail(id_start, fmt::format("expected a 3-digit (standard) or 8-digit (extended) "
                                      "identifier, got {} characters",
                                      id_digits));
  }
  std::uint32_t id = 0;
  for (std::size_t k = id_start; k < i; ++k) {
    const int v = HexValue(line[k]);
    if (v < 0) return fail(k, fmt::format("'{}' is not a hex digit", line[k]));
    id = (id << 4) | static_cast<std::uint32_t>(v);
  }
  Frame& frame = out.frame;
  if (id_digits == 3) {
    if (id > kStandardIdMask) return fail(id_start, "standard identifier above 7FF");
    frame.id = id;
  } else {
    // As can-utils: an 8-digit identifier is extended unless it carries the error flag.
    frame.id = (id & kErrorFlag) != 0 ? (id & (kErrorFlag | kExtendedIdMask))
                                      : ((id & kExtendedIdMask) | kExtendedFlag);
    if ((id & ~(kErrorFlag | kExtendedIdMask)) != 0) {
      return fail(id_start, "identifier has bits set above the 29-bit range");
    }
  }
  ++i;  // '#'
  if (i < line.size() && (line[i] == 'R' || line[i] == 'r')) {
    frame.id |= kRemoteFlag;
    ++i;
    if (i < line.size()) {
      if (line[i] < '0' || line[i] > '8') return fail(i, "expected a length digit 0..8 after 'R'");
      frame.len = static_cast<std::uint8_t>(line[i] - '0');
      ++i;
    }
    if (i != line.size()) return fail(i, "unexpected text after the remote frame");
  } else {
    std::uint8_t len = 0;
    while (i < line.size()) {
      if (line[i] == '.') {  // can-utils allows '.' between bytes
        ++i;
        continue;
      }
      if (len == kMaxDataLength) return fail(i, "more than 8 data bytes");
      if (i + 1 >= line.size()) return fail(i, "odd number of hex digits in the data");
      const int hi = HexValue(line[i]);
      const int lo = HexValue(line[i + 1]);
      if (hi < 0) return fail(i, fmt::format("'{}' is not a hex digit", line[i]));
      if (lo < 0) return fail(i + 1, fmt::format("'{}' is not a hex digit", line[i + 1]));
      frame.data[len++] = static_cast<std::uint8_t>((hi << 4) | lo);
      i += 2;
    }
    frame.len = len;
  }
  frame.stamp_ns = static_cast<std::int64_t>(seconds) * 1'000'000'000 + static_cast<std::int64_t>(fraction);
  return out;
}

std::vector<LoggedFrame> ReadCandumpLog(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open the CAN log", file.string()));
  std::vector<LoggedFrame> frames;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) {
      continue;
    }
    std::string error;
    std::optional<LoggedFrame> frame = ParseCandumpLine(line, &error);
    if (!frame) {
      // error is "column N: ..."; put it into file:line:column form.
      const std::size_t colon = error.find(':');
      const std::string column = error.substr(7, colon - 7);
      throw std::runtime_error(
          fmt::format("{}:{}:{}: {}", file.string(), number, column, error.substr(colon + 2)));
    }
    frames.push_back(std::move(*frame));
  }
  if (in.bad()) throw std::runtime_error(fmt::format("{}: read error", file.string()));
  return frames;
}

}  // namespace cubreach::socketcan
