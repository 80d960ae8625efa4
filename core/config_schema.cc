#include "core/config_schema.h"

#include <sstream>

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

YAML::Node ParseYaml(std::string_view text, const std::string& file) {
  try {
    YAML::Node root = YAML::Load(std::string(text));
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
