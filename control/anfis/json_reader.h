#pragma once

/// @file
/// Typed reads out of a parsed JSON document that name the JSON pointer of a bad value, shared
/// by the model files (anfis/model_file, forward_model/bundle): each throws its own `Error`
/// (constructed from the message "SOURCE: /json/pointer: what is wrong").

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/config_schema.h"

namespace cubreach::anfis {

template <class Error>
class JsonReader {
 public:
  using Json = nlohmann::ordered_json;

  explicit JsonReader(std::string source) : source_(std::move(source)) {}
  const std::string& source() const { return source_; }

  /// The document `text` (from `source`); a syntax error says where ("SOURCE:LINE:COLUMN: not
  /// valid JSON: …"), quoting at most a short excerpt of what nlohmann read.
  Json Parse(std::string_view text) const;

  [[noreturn]] void Fail(const std::string& where, const std::string& message) const {
    throw Error(fmt::format("{}: {}: {}", source_, where.empty() ? "/" : where, message));
  }
  const Json& Member(const Json& obj, const std::string& where, const char* key) const {
    if (!obj.is_object()) Fail(where, "expected an object");
    const auto it = obj.find(key);
    if (it == obj.end()) Fail(where, fmt::format("missing key '{}'", key));
    return *it;
  }
  /// The member `key`, or null when `obj` has none (or it is null).
  const Json* Optional(const Json& obj, const char* key) const {
    if (!obj.is_object()) return nullptr;
    const auto it = obj.find(key);
    return it == obj.end() || it->is_null() ? nullptr : &*it;
  }
  double Number(const Json& v, const std::string& where) const {
    if (!v.is_number()) Fail(where, "expected a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) Fail(where, "the number is not finite");
    return d;
  }
  std::int64_t Integer(const Json& v, const std::string& where, std::int64_t lo,
                       std::int64_t hi) const {
    if (!v.is_number_integer()) Fail(where, "expected an integer");
    const auto i = v.get<std::int64_t>();
    if (i < lo || i > hi) {
      Fail(where, fmt::format("expected an integer in [{}, {}], got {}", lo, hi, i));
    }
    return i;
  }
  std::string String(const Json& v, const std::string& where) const {
    if (!v.is_string()) Fail(where, "expected a string");
    return v.get<std::string>();
  }
  const Json& Array(const Json& v, const std::string& where) const {
    if (!v.is_array()) Fail(where, "expected an array");
    return v;
  }
  std::vector<double> Numbers(const Json& v, const std::string& where) const {
    if (!v.is_array()) Fail(where, "expected an array of numbers");
    std::vector<double> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      out.push_back(Number(v[i], fmt::format("{}/{}", where, i)));
    }
    return out;
  }
  template <std::size_t N>
  std::array<double, N> Fixed(const Json& v, const std::string& where) const {
    const std::vector<double> values = Numbers(v, where);
    if (values.size() != N) {
      Fail(where, fmt::format("expected {} numbers, got {}", N, values.size()));
    }
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = values[i];
    return out;
  }
  std::pair<double, double> Range(const Json& v, const std::string& where) const {
    const std::vector<double> r = Numbers(v, where);
    if (r.size() != 2) Fail(where, "a range is [min, max]");
    if (r[0] > r[1]) Fail(where, "range min > max");
    return {r[0], r[1]};
  }

 private:
  std::string source_;
};

/// The 1-based line and column of byte `byte` (1-based, as nlohmann's parse errors count) of
/// `text`.
inline std::pair<int, int> LineColumn(std::string_view text, std::size_t byte) {
  int line = 1;
  int col = 1;
  for (std::size_t i = 0; i < text.size() && i + 1 < byte; ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

template <class Error>
typename JsonReader<Error>::Json JsonReader<Error>::Parse(std::string_view text) const {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    const auto [line, col] = LineColumn(text, e.byte);
    std::string what = e.what();
    // nlohmann prefixes "[json.exception.parse_error.101] parse error at line 1, column 2: ".
    const auto colon = what.find(": ");
    if (colon != std::string::npos) what = what.substr(colon + 2);
    // nlohmann quotes the token it last read, which may be the whole input.
    throw Error(fmt::format("{}:{}:{}: not valid JSON: {}", source_, line, col,
                            config::Excerpt(what, 160)));
  } catch (const Json::exception& e) {  // e.g. a number beyond double's range (found by fuzzing)
    std::string what = e.what();
    if (const auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    throw Error(fmt::format("{}: not valid JSON: {}", source_, config::Excerpt(what, 160)));
  }
}

}  // namespace cubreach::anfis
