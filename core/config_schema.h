#pragma once

/// @file
/// Typed YAML configuration: a struct is described once (keys, documentation, checks), and
/// from that description cubreach loads it strictly (every key checked, unknown keys and
/// duplicates rejected, errors naming file, line, column and key), prints the effective
/// configuration, and documents every default.
///
/// A module makes its config struct loadable by specialising `config::Schema`:
/// @code
///   struct LoopConfig { double period_s{0.001}; int priority{0}; };
///   template <> struct config::Schema<LoopConfig> {
///     static void Describe(config::Fields<LoopConfig>* f) {
///       f->Add("period_s", &LoopConfig::period_s, "Loop period [s]", config::Range(1e-5, 1.0));
///       f->Add("priority", &LoopConfig::priority, "SCHED_FIFO priority, 0 = none", config::Range(0, 99));
///     }
///   };
///   LoopConfig c = config::LoadFile<LoopConfig>("loop.yaml");
/// @endcode

#include <array>
#include <charconv>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace cubreach::config {

/// A configuration problem, located in its file. `what()` reads
/// "FILE:LINE:COLUMN: KEY: MESSAGE" (line and column are 1-based; 0 when unknown).
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, int column, std::string key, std::string message);

  const std::string& file() const { return file_; }
  int line() const { return line_; }
  int column() const { return column_; }
  /// Dotted path of the offending key, e.g. "robot.right_arm[2].max_velocity".
  const std::string& key() const { return key_; }
  /// What was wrong and what was expected, without the location.
  const std::string& message() const { return message_; }

 private:
  std::string file_;
  int line_{};
  int column_{};
  std::string key_;
  std::string message_;
};

/// Tracks the file and key path while a document is loaded, to locate errors.
class Context {
 public:
  explicit Context(std::string file) : file_(std::move(file)) {}
  Context(std::string file, std::string base_key);

  const std::string& file() const { return file_; }
  /// Enters key `segment`; `key_mark` (where the key is written) locates errors about an
  /// empty value, whose own position yaml-cpp reports as the start of the next line.
  void Push(std::string segment, YAML::Mark key_mark = YAML::Mark::null_mark()) {
    path_.push_back(std::move(segment));
    marks_.push_back(key_mark);
  }
  void Pop() {
    path_.pop_back();
    marks_.pop_back();
  }
  /// The dotted key of the value being loaded ("" at the document root).
  std::string Key() const;
  /// Throws a ConfigError located at `node`.
  [[noreturn]] void Fail(const YAML::Node& node, const std::string& message) const;

 private:
  std::string file_;
  std::vector<std::string> path_;
  std::vector<YAML::Mark> marks_;
};

/// Renders a node briefly for "got ..." in messages.
std::string Describe(const YAML::Node& node);

/// `text` as an error message may quote it: at most `max_bytes` of it, bytes that are not
/// printable ASCII as \xNN, and when it was cut, how long it was ("abc… (52428800 bytes)").
/// An error names what is wrong, it does not echo a file back.
std::string Excerpt(std::string_view text, std::size_t max_bytes = 48);

/// Specialise with `static void Describe(Fields<T>* fields)` to make T a config section.
template <typename T>
struct Schema;

/// Specialise with `static constexpr std::array<std::pair<E, std::string_view>, N> kNames`
/// to make an enum loadable by name.
template <typename E>
struct EnumNames;

template <typename T>
concept HasSchema = requires(void* fields) { &Schema<T>::Describe; };

template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires { EnumNames<E>::kNames; };

/// A part of a document kept as raw YAML, for a component that loads it with its own schema
/// later (e.g. the options of the backend a config selects). Remembers where it came from.
struct Section {
  YAML::Node node;
  std::string file;
  std::string key;
  bool present() const { return node.IsDefined() && !node.IsNull(); }
};

/// How values of type T are read from and written to YAML.
template <typename T, typename Enable = void>
struct Codec;

namespace internal {
template <typename T>
struct IsVector : std::false_type {};
template <typename T, typename A>
struct IsVector<std::vector<T, A>> : std::true_type {};
template <typename T>
struct IsOptional : std::false_type {};
template <typename T>
struct IsOptional<std::optional<T>> : std::true_type {};
template <typename T>
struct IsArray : std::false_type {};
template <typename T, std::size_t N>
struct IsArray<std::array<T, N>> : std::true_type {};
template <typename T>
struct IsStringMap : std::false_type {};
template <typename T, typename C, typename A>
struct IsStringMap<std::map<std::string, T, C, A>> : std::true_type {};

/// Parses a finite number strictly (no trailing junk, no inf/nan).
std::optional<double> ParseDouble(std::string_view text);
std::optional<std::int64_t> ParseInteger(std::string_view text);
const std::string& ScalarOrFail(const YAML::Node& node, Context* ctx, std::string_view expected);
std::string FormatDouble(double value);
}  // namespace internal

template <>
struct Codec<bool> {
  static std::string TypeName() { return "a boolean (true or false)"; }
  static void Load(const YAML::Node& node, bool* out, Context* ctx);
  static YAML::Node Dump(bool value) { return YAML::Node(value); }
};

template <>
struct Codec<std::string> {
  static std::string TypeName() { return "a string"; }
  static void Load(const YAML::Node& node, std::string* out, Context* ctx) {
    *out = internal::ScalarOrFail(node, ctx, TypeName());
  }
  static YAML::Node Dump(const std::string& value) { return YAML::Node(value); }
};

template <>
struct Codec<std::filesystem::path> {
  static std::string TypeName() { return "a file path"; }
  static void Load(const YAML::Node& node, std::filesystem::path* out, Context* ctx) {
    *out = internal::ScalarOrFail(node, ctx, TypeName());
  }
  static YAML::Node Dump(const std::filesystem::path& value) { return YAML::Node(value.string()); }
};

template <std::floating_point T>
struct Codec<T> {
  static std::string TypeName() { return "a number"; }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    const std::string& text = internal::ScalarOrFail(node, ctx, TypeName());
    const std::optional<double> value = internal::ParseDouble(text);
    if (!value) ctx->Fail(node, fmt::format("expected {}, got '{}'", TypeName(), Excerpt(text)));
    *out = static_cast<T>(*value);
  }
  static YAML::Node Dump(T value) { return YAML::Node(internal::FormatDouble(value)); }
};

template <typename T>
  requires(std::integral<T> && !std::same_as<T, bool>)
struct Codec<T> {
  static std::string TypeName() { return "an integer"; }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    const std::string& text = internal::ScalarOrFail(node, ctx, TypeName());
    const std::optional<std::int64_t> value = internal::ParseInteger(text);
    if (!value) ctx->Fail(node, fmt::format("expected {}, got '{}'", TypeName(), Excerpt(text)));
    if (*value < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
        static_cast<std::uint64_t>(*value) >
            static_cast<std::uint64_t>(std::numeric_limits<T>::max())) {
      ctx->Fail(node, fmt::format("integer {} does not fit this setting", *value));
    }
    *out = static_cast<T>(*value);
  }
  static YAML::Node Dump(T value) { return YAML::Node(value); }
};

template <NamedEnum E>
struct Codec<E> {
  static std::string TypeName() {
    std::string names;
    for (const auto& [value, name] : EnumNames<E>::kNames) {
      names += names.empty() ? "" : ", ";
      names += name;
    }
    return "one of: " + names;
  }
  static void Load(const YAML::Node& node, E* out, Context* ctx) {
    const std::string& text = internal::ScalarOrFail(node, ctx, TypeName());
    for (const auto& [value, name] : EnumNames<E>::kNames) {
      if (text == name) {
        *out = value;
        return;
      }
    }
    ctx->Fail(node, fmt::format("expected {}, got '{}'", TypeName(), Excerpt(text)));
  }
  static YAML::Node Dump(E value) {
    for (const auto& [v, name] : EnumNames<E>::kNames) {
      if (v == value) return YAML::Node(std::string(name));
    }
    return YAML::Node("?");
  }
};

/// The name of an enum value as written in config files.
template <NamedEnum E>
std::string_view NameOf(E value) {
  for (const auto& [v, name] : EnumNames<E>::kNames) {
    if (v == value) return name;
  }
  return "?";
}

namespace internal {
/// Loads the first `n` elements of the sequence `node` into `(*out)[i]`, each under its index
/// in the error's key (the list and array codecs).
template <typename Container>
void LoadElements(const YAML::Node& node, std::size_t n, Container* out, Context* ctx) {
  for (std::size_t i = 0; i < n; ++i) {
    ctx->Push(fmt::format("[{}]", i));
    Codec<typename Container::value_type>::Load(node[i], &(*out)[i], ctx);
    ctx->Pop();
  }
}
template <typename Container>
YAML::Node DumpElements(const Container& value) {
  YAML::Node node(YAML::NodeType::Sequence);
  for (const auto& element : value) {
    node.push_back(Codec<typename Container::value_type>::Dump(element));
  }
  return node;
}
}  // namespace internal

template <typename T>
  requires internal::IsVector<T>::value
struct Codec<T> {
  using Element = typename T::value_type;
  static std::string TypeName() { return "a list (each " + Codec<Element>::TypeName() + ")"; }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    if (!node.IsSequence()) ctx->Fail(node, "expected " + TypeName() + ", got " + Describe(node));
    out->clear();
    out->resize(node.size());
    internal::LoadElements(node, node.size(), out, ctx);
  }
  static YAML::Node Dump(const T& value) { return internal::DumpElements(value); }
};

template <typename T>
  requires internal::IsArray<T>::value
struct Codec<T> {
  using Element = typename T::value_type;
  static constexpr std::size_t kSize = std::tuple_size_v<T>;
  static std::string TypeName() {
    return fmt::format("a list of exactly {} (each {})", kSize, Codec<Element>::TypeName());
  }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    if (!node.IsSequence() || node.size() != kSize) {
      ctx->Fail(node, "expected " + TypeName() + ", got " + Describe(node));
    }
    internal::LoadElements(node, kSize, out, ctx);
  }
  static YAML::Node Dump(const T& value) { return internal::DumpElements(value); }
};

template <typename T>
  requires internal::IsOptional<T>::value
struct Codec<T> {
  using Element = typename T::value_type;
  static std::string TypeName() { return Codec<Element>::TypeName() + " or null"; }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    if (node.IsNull()) {
      out->reset();
      return;
    }
    Element value{};
    Codec<Element>::Load(node, &value, ctx);
    *out = std::move(value);
  }
  static YAML::Node Dump(const T& value) {
    return value ? Codec<Element>::Dump(*value) : YAML::Node(YAML::NodeType::Null);
  }
};

template <typename T>
  requires internal::IsStringMap<T>::value
struct Codec<T> {
  using Element = typename T::mapped_type;
  static std::string TypeName() { return "a mapping (each value " + Codec<Element>::TypeName() + ")"; }
  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    if (!node.IsMap()) ctx->Fail(node, "expected " + TypeName() + ", got " + Describe(node));
    out->clear();
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string key = it->first.Scalar();
      ctx->Push(key, it->first.Mark());
      if (out->count(key) != 0) ctx->Fail(it->first, "duplicate key");
      Codec<Element>::Load(it->second, &(*out)[key], ctx);
      ctx->Pop();
    }
  }
  static YAML::Node Dump(const T& value) {
    YAML::Node node(YAML::NodeType::Map);
    for (const auto& [key, element] : value) node[key] = Codec<Element>::Dump(element);
    return node;
  }
};

template <>
struct Codec<Section> {
  static std::string TypeName() { return "a mapping"; }
  static void Load(const YAML::Node& node, Section* out, Context* ctx) {
    if (!node.IsNull() && !node.IsMap()) ctx->Fail(node, "expected a mapping, got " + Describe(node));
    out->node = node;
    out->file = ctx->file();
    out->key = ctx->Key();
  }
  // A copy: yaml-cpp merges the nodes of two documents when one is put into the other, so
  // dumping the node itself would make its document hold the dump (and every later dump).
  static YAML::Node Dump(const Section& value) {
    return value.node.IsDefined() ? YAML::Clone(value.node) : YAML::Node(YAML::NodeType::Null);
  }
};

// ---------------------------------------------------------------------------------------------
// Checks: callables that return an "expected ..." text when a value is not acceptable.

/// Value within [lo, hi].
template <typename N>
struct Range {
  // A constructor (not an aggregate) so that Range(lo, hi) also builds with clang 14, which has
  // no parenthesised aggregate initialisation.
  constexpr Range(N low, N high) : lo(low), hi(high) {}
  N lo;
  N hi;
  template <typename V>
  std::optional<std::string> operator()(const V& v) const {
    if (v >= lo && v <= hi) return std::nullopt;
    return fmt::format("expected a value in [{}, {}], got {}", lo, hi, v);
  }
};
template <typename N>
Range(N, N) -> Range<N>;

/// Value > 0.
struct Positive {
  template <typename V>
  std::optional<std::string> operator()(const V& v) const {
    if (v > V{}) return std::nullopt;
    return fmt::format("expected a value > 0, got {}", v);
  }
};

/// Non-empty string or list.
struct NonEmpty {
  template <typename V>
  std::optional<std::string> operator()(const V& v) const {
    if (!v.empty()) return std::nullopt;
    return std::string("expected a non-empty value");
  }
};

/// Every element of a list within [lo, hi].
template <typename N>
struct EachInRange {
  constexpr EachInRange(N low, N high) : lo(low), hi(high) {}
  N lo;
  N hi;
  template <typename V>
  std::optional<std::string> operator()(const V& values) const {
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (!(values[i] >= lo && values[i] <= hi)) {
        return fmt::format("expected every element in [{}, {}], element {} is {}", lo, hi, i,
                           values[i]);
      }
    }
    return std::nullopt;
  }
};
template <typename N>
EachInRange(N, N) -> EachInRange<N>;

/// Marks a field that must be present.
struct Required {};

/// Marks a field a running program may take from a reloaded file (cubreachd's reload): the
/// one list of what is tunable. On a section, every key below it is tunable.
struct Tunable {};

/// A problem found by a cross-field check: the key it concerns and what was expected.
struct Problem {
  std::string key;
  std::string message;
};

namespace internal {
struct DocLine {
  int depth;
  std::string key;
  std::string value;  // YAML of the default, "" for sections
  std::string doc;
  std::string type;
};
template <typename T>
void CollectDocs(const T& defaults, int depth, std::vector<DocLine>* lines);
}  // namespace internal

/// Whether the dotted `key` of T ("safety.overrun_streak", "vision.objects[0].color") is
/// marked Tunable, itself or a section above it. Unknown keys are not.
template <typename T>
bool IsTunableKey(std::string_view key);
/// Copies every Tunable field of `from` into `to`, the rest of `to` kept.
template <typename T>
void CopyTunables(const T& from, T* to);

/// The list of keys of a config struct, filled by `Schema<T>::Describe`.
template <typename T>
class Fields {
 public:
  struct Entry {
    std::string key;
    std::string doc;
    bool required{false};
    bool tunable{false};
    std::function<std::string()> type_name;
    std::function<void(const YAML::Node&, T*, Context*)> load;
    std::function<YAML::Node(const T&)> dump;
    /// Documents a nested section's keys; empty for plain values.
    std::function<void(const T&, int, std::vector<internal::DocLine>*)> document;
    /// Copies the member from one struct to another.
    std::function<void(const T&, T*)> copy;
    /// A nested section's: whether its key (below this one) is tunable, and the copy of its
    /// tunable keys; empty for plain values.
    std::function<bool(std::string_view)> tunable_below;
    std::function<void(const T&, T*)> copy_tunables_below;
  };

  /// Adds key `key` stored in `member`, documented by `doc`, accepted when every check
  /// passes. A check is `Required{}` or a callable returning std::optional<std::string>.
  template <typename M, typename... Checks>
  void Add(std::string key, M T::*member, std::string doc, Checks... checks) {
    Entry entry;
    entry.key = std::move(key);
    entry.doc = std::move(doc);
    entry.required = (std::is_same_v<Checks, Required> || ...);
    entry.tunable = (std::is_same_v<Checks, Tunable> || ...);
    entry.type_name = [] { return Codec<M>::TypeName(); };
    entry.load = [member, checks...](const YAML::Node& node, T* out, Context* ctx) {
      M value{};
      Codec<M>::Load(node, &value, ctx);
      std::optional<std::string> problem;
      ((problem = problem ? problem : RunCheck(checks, value)), ...);
      if (problem) ctx->Fail(node, *problem);
      out->*member = std::move(value);
    };
    entry.dump = [member](const T& value) { return Codec<M>::Dump(value.*member); };
    entry.copy = [member](const T& from, T* to) { to->*member = from.*member; };
    if constexpr (HasSchema<M>) {
      entry.document = [member](const T& value, int depth, std::vector<internal::DocLine>* lines) {
        internal::CollectDocs(value.*member, depth, lines);
      };
      entry.tunable_below = [](std::string_view below) { return IsTunableKey<M>(below); };
      entry.copy_tunables_below = [member](const T& from, T* to) {
        CopyTunables(from.*member, &(to->*member));
      };
    }
    entries_.push_back(std::move(entry));
  }

  /// Adds the keys of T's base class B (its own Schema) at this level, as if each were added
  /// here. `Tunable{}` marks every one of them tunable: a struct of what may change at run
  /// time, the rest of T being its set-up.
  template <typename B, typename... Marks>
    requires(std::is_base_of_v<B, T> && HasSchema<B>)
  void Include(Marks...) {
    constexpr bool kTunable = (std::is_same_v<Marks, Tunable> || ...);
    Fields<B> base;
    Schema<B>::Describe(&base);
    for (const auto& b : base.entries()) {
      Entry entry;
      entry.key = b.key;
      entry.doc = b.doc;
      entry.required = b.required;
      entry.tunable = b.tunable || kTunable;
      entry.type_name = b.type_name;
      entry.load = [load = b.load](const YAML::Node& node, T* out, Context* ctx) {
        load(node, out, ctx);
      };
      entry.dump = [dump = b.dump](const T& value) { return dump(value); };
      entry.copy = [copy = b.copy](const T& from, T* to) { copy(from, to); };
      if (b.document) {
        entry.document = [document = b.document](const T& value, int depth,
                                                 std::vector<internal::DocLine>* lines) {
          document(value, depth, lines);
        };
      }
      entry.tunable_below = b.tunable_below;
      if (b.copy_tunables_below) {
        entry.copy_tunables_below = [copy = b.copy_tunables_below](const T& from, T* to) {
          copy(from, to);
        };
      }
      entries_.push_back(std::move(entry));
    }
    for (const auto& check : base.validators()) {
      validators_.push_back([check](const T& value) { return check(value); });
    }
  }

  /// Adds a check that involves several fields; it runs after all fields are loaded.
  void Validate(std::function<std::optional<Problem>(const T&)> check) {
    validators_.push_back(std::move(check));
  }

  const std::vector<Entry>& entries() const { return entries_; }
  const std::vector<std::function<std::optional<Problem>(const T&)>>& validators() const {
    return validators_;
  }

 private:
  template <typename Check, typename M>
  static std::optional<std::string> RunCheck(const Check& check, const M& value) {
    if constexpr (std::is_same_v<Check, Required> || std::is_same_v<Check, Tunable>) {
      return std::nullopt;
    } else if constexpr (internal::IsOptional<M>::value) {
      return value ? check(*value) : std::nullopt;  // an absent optional passes every check
    } else {
      return check(value);
    }
  }

  std::vector<Entry> entries_;
  std::vector<std::function<std::optional<Problem>(const T&)>> validators_;
};

/// Loads and dumps a struct through its Schema. `Codec<T>` derives from this for every T
/// with a Schema; a type that needs extra work on load can specialise Codec and reuse it.
template <typename T>
struct SchemaCodec {
  static std::string TypeName() { return "a mapping"; }

  static void Load(const YAML::Node& node, T* out, Context* ctx) {
    Fields<T> fields;
    Schema<T>::Describe(&fields);
    if (!node.IsMap()) {
      if (node.IsNull() && !AnyRequired(fields)) return;  // an empty section keeps defaults
      ctx->Fail(node, fmt::format("expected a mapping with keys {}, got {}", KeyList(fields),
                                  Describe(node)));
    }
    std::set<std::string> seen;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const YAML::Node key_node = it->first;
      if (!key_node.IsScalar()) ctx->Fail(key_node, "expected a plain key");
      const std::string key = key_node.Scalar();
      if (!seen.insert(key).second) {
        ctx->Push(Excerpt(key));
        ctx->Fail(key_node, "duplicate key");
      }
      const auto* entry = Find(fields, key);
      if (entry == nullptr) {
        ctx->Push(Excerpt(key));
        ctx->Fail(key_node, fmt::format("unknown key '{}'; expected one of: {}", Excerpt(key),
                                        KeyList(fields)));
      }
      ctx->Push(key, key_node.Mark());
      entry->load(it->second, out, ctx);
      ctx->Pop();
    }
    for (const auto& entry : fields.entries()) {
      if (entry.required && seen.count(entry.key) == 0) {
        ctx->Fail(node, fmt::format("missing required key '{}' ({})", entry.key,
                                    entry.type_name()));
      }
    }
    for (const auto& check : fields.validators()) {
      if (std::optional<Problem> problem = check(*out)) {
        const YAML::Node at = node[problem->key];
        ctx->Push(problem->key);
        ctx->Fail(at.IsDefined() ? at : node, problem->message);
      }
    }
  }

  static YAML::Node Dump(const T& value) {
    Fields<T> fields;
    Schema<T>::Describe(&fields);
    YAML::Node node(YAML::NodeType::Map);
    for (const auto& entry : fields.entries()) node[entry.key] = entry.dump(value);
    return node;
  }

 private:
  static const typename Fields<T>::Entry* Find(const Fields<T>& fields, const std::string& key) {
    for (const auto& entry : fields.entries()) {
      if (entry.key == key) return &entry;
    }
    return nullptr;
  }
  static bool AnyRequired(const Fields<T>& fields) {
    for (const auto& entry : fields.entries()) {
      if (entry.required) return true;
    }
    return false;
  }
  static std::string KeyList(const Fields<T>& fields) {
    std::string keys;
    for (const auto& entry : fields.entries()) keys += (keys.empty() ? "" : ", ") + entry.key;
    return keys;
  }
};

template <HasSchema T>
struct Codec<T> : SchemaCodec<T> {};

template <typename T>
bool IsTunableKey(std::string_view key) {
  const std::size_t dot = key.find('.');
  const std::string_view head = key.substr(0, dot);
  // A list's element ("objects[0]") is tunable as its list is.
  const std::string_view name = head.substr(0, head.find('['));
  Fields<T> fields;
  Schema<T>::Describe(&fields);
  for (const auto& entry : fields.entries()) {
    if (entry.key != name) continue;
    if (entry.tunable) return true;
    if (dot == std::string_view::npos || head.size() != name.size() || !entry.tunable_below) {
      return false;
    }
    return entry.tunable_below(key.substr(dot + 1));
  }
  return false;
}

template <typename T>
void CopyTunables(const T& from, T* to) {
  Fields<T> fields;
  Schema<T>::Describe(&fields);
  for (const auto& entry : fields.entries()) {
    if (entry.tunable) {
      entry.copy(from, to);
    } else if (entry.copy_tunables_below) {
      entry.copy_tunables_below(from, to);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Entry points.

/// Parses YAML text; a syntax error becomes a ConfigError located in `file`.
YAML::Node ParseYaml(std::string_view text, const std::string& file);
/// The largest YAML file ParseYamlFile reads: configs, colour databases and scenarios are
/// kilobytes; a larger file is a mistake to refuse, not a document to hold in memory.
inline constexpr std::size_t kMaxYamlFileBytes = 16u << 20;
/// Reads and parses a YAML file; a missing or unreadable file, one that is not a regular file
/// (a directory, FIFO or device, said as such) or one over kMaxYamlFileBytes is a ConfigError.
YAML::Node ParseYamlFile(const std::filesystem::path& file);

/// Loads a config struct from YAML text (`name` is used in error messages).
template <typename T>
T LoadString(std::string_view text, const std::string& name) {
  YAML::Node root = ParseYaml(text, name);
  Context ctx(name);
  T value{};
  Codec<T>::Load(root, &value, &ctx);
  return value;
}

/// Loads a config struct from a YAML file.
template <typename T>
T LoadFile(const std::filesystem::path& file) {
  YAML::Node root = ParseYamlFile(file);
  Context ctx(file.string());
  T value{};
  Codec<T>::Load(root, &value, &ctx);
  return value;
}

/// Loads a config struct from a section kept aside by an earlier load.
template <typename T>
T LoadSection(const Section& section) {
  Context ctx(section.file, section.key);
  T value{};
  if (section.node.IsDefined()) Codec<T>::Load(section.node, &value, &ctx);
  return value;
}

/// The configuration as YAML (what `cubreach config check` prints).
template <typename T>
std::string ToYaml(const T& value) {
  YAML::Emitter out;
  out << Codec<T>::Dump(value);
  return out.c_str();
}

namespace internal {
std::string RenderDocumentation(const std::vector<DocLine>& lines);

template <typename T>
void CollectDocs(const T& defaults, int depth, std::vector<DocLine>* lines) {
  Fields<T> fields;
  Schema<T>::Describe(&fields);
  for (const auto& entry : fields.entries()) {
    DocLine line{depth, entry.key, "", entry.doc, entry.type_name()};
    if (entry.document) {
      lines->push_back(line);
      entry.document(defaults, depth + 1, lines);
    } else {
      YAML::Emitter e;
      e << YAML::Flow << entry.dump(defaults);
      line.value = e.c_str();
      lines->push_back(line);
    }
  }
}
}  // namespace internal

/// Every key of T with its default, type and documentation, as commented YAML.
template <typename T>
std::string DocumentDefaults() {
  std::vector<internal::DocLine> lines;
  internal::CollectDocs(T{}, 0, &lines);
  return internal::RenderDocumentation(lines);
}

}  // namespace cubreach::config
