#pragma once

/// @file
/// Checks for config::Fields::Add beyond those of core/config_schema.h, in a header of their own
/// so that adding one rebuilds only the schemas that use it.

#include <fmt/format.h>

#include <cstddef>
#include <optional>
#include <string>

namespace cubreach::config {

/// A list or mapping of at most `max` entries; `why` says what the bound means ("CAN
/// addresses 1..14") and is quoted in the error. The parser's own limit (4096 entries) stops
/// a hostile file; this one says which sizes make sense.
struct MaxSize {
  constexpr MaxSize(std::size_t max_entries, const char* reason) : max(max_entries), why(reason) {}
  std::size_t max;
  const char* why;
  template <typename V>
  std::optional<std::string> operator()(const V& values) const {
    if (values.size() <= max) return std::nullopt;
    return fmt::format("expected at most {} entries ({}), got {}", max, why, values.size());
  }
};

}  // namespace cubreach::config
