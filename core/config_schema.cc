#include "core/config_schema.h"

#include <sstream>
#include <string_view>
#include <vector>

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>

#include "core/bounded_file.h"

namespace cubreach::config {

namespace {
std::string FormatLocation(const std::string& file, int line, int column) {
  if (line <= 0) return file;
  return fmt::format("{}:{}:{}", file, line, column);
}
}  // namespace

ConfigError::ConfigError(std::string file, int line, int column, std::string key,
                         std::string message)
    : std::runtime_error(FormatLocation(file, line, column) + ": " +
                         (key.empty() ? std::string() : key + ": ") + message),
      file_(std::move(file)),
      line_(line),
      column_(column),
      key_(std::move(key)),
      message_(std::move(message)) {}

Context::Context(std::string file, std::string base_key) : file_(std::move(file)) {
  if (!base_key.empty()) Push(std::move(base_key));
}

std::string Context::Key() const {
  std::string key;
  for (const std::string& segment : path_) {
    if (!key.empty() && segment.front() != '[') key += '.';
    key += segment;
  }
  return key;
}

void Context::Fail(const YAML::Node& node, const std::string& message) const {
  int line = 0;
  int column = 0;
  if (node.IsDefined()) {
    YAML::Mark mark = node.Mark();
    if (node.IsNull() && !marks_.empty() && !marks_.back().is_null()) {
      // An empty value: point at its key (the column just after "key:").
      mark = marks_.back();
      mark.column += static_cast<int>(path_.back().size()) + 1;
    }
    if (mark.line >= 0) {
      line = mark.line + 1;
      column = mark.column + 1;
    }
  }
  throw ConfigError(file_, line, column, Key(), message);
}

std::string Excerpt(std::string_view text, std::size_t max_bytes) {
  std::string out;
  std::size_t shown = 0;
  for (; shown < text.size() && out.size() < max_bytes; ++shown) {
    const auto c = static_cast<unsigned char>(text[shown]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      out += fmt::format("\\x{:02X}", c);
    }
  }
  if (shown < text.size()) out += fmt::format("… ({} bytes)", text.size());
  return out;
}

std::string Describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + Excerpt(node.Scalar()) + "'";
  if (node.IsSequence()) return fmt::format("a list of {}", node.size());
  if (node.IsMap()) return "a mapping";
  return "an unknown node";
}

namespace internal {

std::optional<double> ParseDouble(std::string_view text) {
  while (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double value = 0.0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end || text.empty() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

std::optional<std::int64_t> ParseInteger(std::string_view text) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  std::int64_t value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end || text.empty()) return std::nullopt;
  return value;
}

const std::string& ScalarOrFail(const YAML::Node& node, Context* ctx, std::string_view expected) {
  if (!node.IsScalar()) ctx->Fail(node, fmt::format("expected {}, got {}", expected, Describe(node)));
  return node.Scalar();
}

std::string FormatDouble(double value) {
  // Shortest text that reads back to the same double.
  return fmt::format("{}", value);
}

std::string RenderDocumentation(const std::vector<DocLine>& lines) {
  std::string out;
  for (const DocLine& line : lines) {
    const std::string indent(static_cast<std::size_t>(line.depth) * 2, ' ');
    if (!line.doc.empty() || !line.type.empty()) {
      out += indent + "# " + line.doc;
      if (!line.type.empty()) out += (line.doc.empty() ? "" : " ") + std::string("(") + line.type + ")";
      out += '\n';
    }
    out += indent + line.key + ":" + (line.value.empty() ? "" : " " + line.value) + '\n';
  }
  return out;
}

}  // namespace internal

void Codec<bool>::Load(const YAML::Node& node, bool* out, Context* ctx) {
  const std::string& text = internal::ScalarOrFail(node, ctx, TypeName());
  if (text == "true") {
    *out = true;
  } else if (text == "false") {
    *out = false;
  } else {
    ctx->Fail(node, fmt::format("expected {}, got '{}'", TypeName(), Excerpt(text)));
  }
}

namespace {

// The most entries one list or mapping of a YAML file may have, and the most nodes one
// document may have: no file cubreach reads comes near (the longest list, a colour histogram's,
// has 180 rows of 256), and yaml-cpp needs about a kilobyte per node, so a 16 MiB file of
// short entries would otherwise take gigabytes before a schema could refuse it.
constexpr std::size_t kMaxYamlCollectionEntries = 4096;
constexpr std::size_t kMaxYamlNodes = 1u << 18;

// Walks a document's events without building it, so that a list or mapping longer than any
// cubreach file holds, or a document of more nodes, is refused at the entry over the bound,
// before yaml-cpp builds a tree of it (a million-entry list took 1.3 GB and 90 s to load).
class BoundsCheck : public YAML::EventHandler {
 public:
  explicit BoundsCheck(const std::string& file) : file_(file) {}
  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { Node(mark, {}); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override { Node(mark, {}); }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                const std::string& value) override {
    Node(mark, value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    Node(mark, {});
    frames_.push_back(Frame{true});
  }
  void OnSequenceEnd() override { frames_.pop_back(); }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    Node(mark, {});
    frames_.push_back(Frame{false});
  }
  void OnMapEnd() override { frames_.pop_back(); }

 private:
  struct Frame {
    bool sequence;
    std::size_t entries{0};
    bool at_key{true};
    std::string key{};  // of the entry being read
  };

  // A node begins at `mark`, as an entry (or a key) of the collection it is in.
  void Node(const YAML::Mark& mark, std::string_view scalar) {
    if (++nodes_ > kMaxYamlNodes) {
      Fail(mark, Key(frames_.size()),
           fmt::format("the document has more than {} nodes; no file cubreach reads holds as "
                       "many",
                       kMaxYamlNodes));
    }
    if (frames_.empty()) return;
    Frame& frame = frames_.back();
    if (frame.sequence || frame.at_key) {
      if (++frame.entries > kMaxYamlCollectionEntries) {
        Fail(mark, Key(frames_.size() - 1),
             fmt::format("more than {} entries in one {}; no {} of a file cubreach reads holds "
                         "as many",
                         kMaxYamlCollectionEntries, frame.sequence ? "list" : "mapping",
                         frame.sequence ? "list" : "mapping"));
      }
      frame.key = frame.sequence ? fmt::format("[{}]", frame.entries - 1) : Excerpt(scalar);
    }
    if (!frame.sequence) frame.at_key = !frame.at_key;
  }
  // The dotted key of the collection frames_[depth] (the entries its parents are in).
  std::string Key(std::size_t depth) const {
    std::string key;
    for (std::size_t i = 0; i < depth && i < frames_.size(); ++i) {
      const std::string& part = frames_[i].key;
      if (!key.empty() && !part.starts_with('[')) key += '.';
      key += part;
    }
    return key;
  }
  [[noreturn]] void Fail(const YAML::Mark& mark, const std::string& key,
                         const std::string& message) const {
    throw ConfigError(file_, mark.line + 1, mark.column + 1, key, message);
  }

  const std::string& file_;
  std::vector<Frame> frames_;
  std::size_t nodes_{0};
};

}  // namespace

YAML::Node ParseYaml(std::string_view text, const std::string& file) {
  try {
    const std::string owned(text);
    {
      std::istringstream in(owned);
      YAML::Parser parser(in);
      BoundsCheck check(file);
      parser.HandleNextDocument(check);  // throws at the first bound passed
    }
    YAML::Node root = YAML::Load(owned);
    if (!root.IsDefined() || root.IsNull()) {
      throw ConfigError(file, 0, 0, "", "the document is empty; expected a mapping");
    }
    return root;
  } catch (const YAML::ParserException& e) {
    throw ConfigError(file, e.mark.line + 1, e.mark.column + 1, "",
                      "YAML syntax error: " + e.msg);
  }
}

YAML::Node ParseYamlFile(const std::filesystem::path& file) {
  std::string text;
  try {
    text = files::ReadRegularFile(file, kMaxYamlFileBytes);
  } catch (const files::FileError& e) {
    throw ConfigError(file.string(), 0, 0, "", e.reason());
  }
  return ParseYaml(text, file.string());
}

}  // namespace cubreach::config
