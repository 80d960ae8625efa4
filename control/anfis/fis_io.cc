#include "control/anfis/fis_io.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <vector>

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/config_schema.h"

namespace cubreach::anfis {

FisError::FisError(std::string source, int line, int column, const std::string& message)
    : std::runtime_error(fmt::format("{}:{}:{}: {}", source, line, column, message)),
      line_(line),
      column_(column) {}

namespace {

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// One "Key=Value" entry of a section, with where its value starts.
struct Entry {
  std::string value;
  int line{0};
  int column{0};  // 1-based column of the value
};

struct Section {
  std::string name;
  int line{0};
  std::map<std::string, Entry> entries;  // lower-case key
  std::vector<Entry> rule_lines;         // [Rules] only
};

// A cursor over one value, reporting errors at the right column.
class Cursor {
 public:
  Cursor(const std::string& source, const Entry& e)
      : source_(source), text_(e.value), line_(e.line), col0_(e.column) {}

  [[noreturn]] void Fail(const std::string& message) const {
    throw FisError(source_, line_, col0_ + static_cast<int>(pos_), message);
  }
  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t')) ++pos_;
  }
  bool AtEnd() {
    SkipSpace();
    return pos_ >= text_.size();
  }
  char Peek() {
    SkipSpace();
    return pos_ < text_.size() ? text_[pos_] : '\0';
  }
  void Expect(char c) {
    if (Peek() != c) Fail(fmt::format("expected '{}'", c));
    ++pos_;
  }
  std::string Quoted() {
    if (Peek() != '\'') Fail("expected a quoted string");
    const std::size_t start = ++pos_;
    const std::size_t end = text_.find('\'', start);
    if (end == std::string::npos) Fail("unterminated string");
    pos_ = end + 1;
    return text_.substr(start, end - start);
  }
  double Number() {
    SkipSpace();
    const std::size_t start = pos_;
    while (pos_ < text_.size() &&
           (std::isalnum(static_cast<unsigned char>(text_[pos_])) || text_[pos_] == '.' ||
            text_[pos_] == '-' || text_[pos_] == '+')) {
      ++pos_;
    }
    const char* first = text_.data() + start;
    const char* last = text_.data() + pos_;
    if (first != last && *first == '+') ++first;
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (start == pos_ || ec != std::errc() || ptr != last) {
      pos_ = start;
      Fail(fmt::format("'{}' is not a number",
                       config::Excerpt(std::string_view(text_.data() + start, last))));
    }
    if (!std::isfinite(v)) {
      pos_ = start;
      Fail("the number is not finite");
    }
    return v;
  }
  int Integer() {
    const std::size_t start = pos_;
    const double v = Number();
    if (v != std::floor(v) || std::fabs(v) > 1e6) {
      pos_ = start;
      Fail(fmt::format("expected an integer, found {}", v));
    }
    return static_cast<int>(v);
  }
  std::vector<double> Vector() {
    Expect('[');
    std::vector<double> out;
    for (;;) {
      const char c = Peek();
      if (c == ']') {
        ++pos_;
        break;
      }
      if (c == '\0') Fail("unterminated vector (missing ']')");
      if (c == ',' || c == ';') {
        ++pos_;
        continue;
      }
      out.push_back(Number());
    }
    return out;
  }
  void ExpectEnd() {
    if (!AtEnd()) Fail(fmt::format("unexpected '{}'", config::Excerpt(text_.substr(pos_))));
  }
  std::size_t pos() const { return pos_; }

 private:
  const std::string& source_;
  const std::string& text_;
  int line_;
  int col0_;
  std::size_t pos_{0};
};

std::vector<Section> SplitSections(std::string_view text, const std::string& source) {
  std::vector<Section> sections;
  int line_no = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string line(text.substr(start, end - start));
    start = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::size_t b = 0;
    while (b < line.size() && (line[b] == ' ' || line[b] == '\t')) ++b;
    std::size_t e = line.size();
    while (e > b && (line[e - 1] == ' ' || line[e - 1] == '\t')) --e;
    if (b == e || line[b] == '%' || line[b] == '#') {
      if (end == text.size()) break;
      continue;
    }
    if (line.find('\0') != std::string::npos) {
      throw FisError(source, line_no, static_cast<int>(line.find('\0')) + 1,
                     "a NUL byte (the file is not text)");
    }
    if (line[b] == '[') {
      const std::size_t close = line.find(']', b);
      if (close == std::string::npos || close + 1 != e) {
        throw FisError(source, line_no, static_cast<int>(b) + 1, "malformed section header");
      }
      Section s;
      s.name = Lower(line.substr(b + 1, close - b - 1));
      s.line = line_no;
      for (const Section& other : sections) {
        if (other.name == s.name) {
          throw FisError(
              source, line_no, static_cast<int>(b) + 1,
              fmt::format("section [{}] appears twice (first on line {})",
                          config::Excerpt(line.substr(b + 1, close - b - 1)), other.line));
        }
      }
      sections.push_back(std::move(s));
    } else if (sections.empty()) {
      throw FisError(source, line_no, static_cast<int>(b) + 1, "text before the first section");
    } else if (sections.back().name == "rules") {
      sections.back().rule_lines.push_back(
          {line.substr(b, e - b), line_no, static_cast<int>(b) + 1});
    } else {
      const std::size_t eq = line.find('=', b);
      if (eq == std::string::npos || eq >= e) {
        throw FisError(source, line_no, static_cast<int>(b) + 1, "expected Key=Value");
      }
      std::size_t ke = eq;
      while (ke > b && (line[ke - 1] == ' ' || line[ke - 1] == '\t')) --ke;
      const std::string key = Lower(line.substr(b, ke - b));
      std::size_t vb = eq + 1;
      while (vb < e && (line[vb] == ' ' || line[vb] == '\t')) ++vb;
      Entry entry{line.substr(vb, e - vb), line_no, static_cast<int>(vb) + 1};
      auto [it, inserted] = sections.back().entries.emplace(key, entry);
      if (!inserted) {
        throw FisError(source, line_no, static_cast<int>(b) + 1,
                       fmt::format("key '{}' appears twice in this section (first on line {})",
                                   config::Excerpt(line.substr(b, ke - b)), it->second.line));
      }
    }
    if (end == text.size()) break;
  }
  return sections;
}

const Section& FindSection(const std::vector<Section>& sections, const std::string& name,
                           const std::string& source, const std::string& display) {
  for (const Section& s : sections) {
    if (s.name == name) return s;
  }
  throw FisError(source, 0, 0, fmt::format("missing section [{}]", display));
}

const Entry& Need(const Section& s, const std::string& key, const std::string& source,
                  const std::string& display) {
  const auto it = s.entries.find(key);
  if (it == s.entries.end()) {
    throw FisError(source, s.line, 1, fmt::format("section [{}] has no {}=", s.name, display));
  }
  return it->second;
}

int NeedCount(const Section& s, const std::string& key, const std::string& source,
              const std::string& display, int min, int max) {
  const Entry& e = Need(s, key, source, display);
  Cursor c(source, e);
  const double v = c.Number();
  c.ExpectEnd();
  if (v != std::floor(v) || v < min || v > max) {
    throw FisError(source, e.line, e.column,
                   fmt::format("{} must be an integer in {}..{}, got {}", display, min, max, v));
  }
  return static_cast<int>(v);
}

std::string NeedString(const Section& s, const std::string& key, const std::string& source,
                       const std::string& display) {
  const Entry& e = Need(s, key, source, display);
  Cursor c(source, e);
  std::string v = c.Quoted();
  c.ExpectEnd();
  return v;
}

std::pair<double, double> NeedRange(const Section& s, const std::string& source) {
  const Entry& e = Need(s, "range", source, "Range");
  Cursor c(source, e);
  const std::vector<double> r = c.Vector();
  c.ExpectEnd();
  if (r.size() != 2 || r[0] > r[1]) {
    throw FisError(source, e.line, e.column, "Range must be [min max] with min ≤ max");
  }
  return {r[0], r[1]};
}

struct ParsedMf {
  std::string name;
  std::string type;
  std::vector<double> params;
  const Entry* entry;
};

ParsedMf ParseMf(const Section& s, int k, const std::string& source) {
  const std::string key = fmt::format("mf{}", k);
  const Entry& e = Need(s, key, source, fmt::format("MF{}", k));
  Cursor c(source, e);
  ParsedMf mf;
  mf.entry = &e;
  mf.name = c.Quoted();
  c.Expect(':');
  mf.type = Lower(c.Quoted());
  c.Expect(',');
  mf.params = c.Vector();
  c.ExpectEnd();
  return mf;
}

std::string Sanitize(const std::string& name) {
  std::string out = name;
  for (char& c : out) {
    if (c == '\'' || c == '\n' || c == '\r') c = '_';
  }
  return out;
}

}  // namespace

Model ParseFis(std::string_view text, const std::string& source,
               std::vector<std::string>* warnings) {
  const std::vector<Section> sections = SplitSections(text, source);
  const Section& sys = FindSection(sections, "system", source, "System");
  ModelSpec spec;
  if (sys.entries.count("name") != 0) spec.name = NeedString(sys, "name", source, "Name");
  {
    const Entry& e = Need(sys, "type", source, "Type");
    const std::string type = Lower(NeedString(sys, "type", source, "Type"));
    if (type == "mamdani") {
      throw FisError(source, e.line, e.column,
                     "Mamdani systems are not supported: ANFIS models are Sugeno (Type='sugeno')");
    }
    if (type != "sugeno") {
      throw FisError(source, e.line, e.column,
                     fmt::format("unsupported system type '{}' (sugeno)", config::Excerpt(type)));
    }
  }
  const int num_inputs = NeedCount(sys, "numinputs", source, "NumInputs", 1, 1000);
  const int num_outputs = NeedCount(sys, "numoutputs", source, "NumOutputs", 0, 1000);
  if (num_outputs != 1) {
    const Entry& e = Need(sys, "numoutputs", source, "NumOutputs");
    throw FisError(
        source, e.line, e.column,
        fmt::format("{} outputs: only single-output systems are supported", num_outputs));
  }
  const int num_rules = NeedCount(sys, "numrules", source, "NumRules", 1, 1000000);
  auto check_method = [&](const char* key, const char* display,
                          std::initializer_list<const char*> allowed, const char* why) {
    const auto it = sys.entries.find(key);
    if (it == sys.entries.end()) return;
    const std::string v = Lower(NeedString(sys, key, source, display));
    for (const char* a : allowed) {
      if (v == a) return;
    }
    throw FisError(source, it->second.line, it->second.column,
                   fmt::format("{}='{}' is not supported: {}", display, config::Excerpt(v), why));
  };
  check_method("andmethod", "AndMethod", {"prod"}, "ANFIS uses the product T-norm (prod)");
  check_method("defuzzmethod", "DefuzzMethod", {"wtaver"},
               "ANFIS uses the normalised weighted average (wtaver)");
  // OrMethod, ImpMethod and AggMethod do not affect a Sugeno output with AND rules.
  check_method("ormethod", "OrMethod", {"max", "probor"}, "use max or probor");
  check_method("impmethod", "ImpMethod", {"min", "prod"}, "use min or prod");
  check_method("aggmethod", "AggMethod", {"max", "sum", "probor"}, "use max, sum or probor");

  for (int j = 1; j <= num_inputs; ++j) {
    const Section& s =
        FindSection(sections, fmt::format("input{}", j), source, fmt::format("Input{}", j));
    InputVariable in;
    in.name = s.entries.count("name") != 0 ? NeedString(s, "name", source, "Name")
                                           : fmt::format("input{}", j);
    std::tie(in.range_min, in.range_max) = NeedRange(s, source);
    const int num_mfs = NeedCount(s, "nummfs", source, "NumMFs", 1, 100000);
    for (int k = 1; k <= num_mfs; ++k) {
      ParsedMf p = ParseMf(s, k, source);
      MembershipFunction mf;
      mf.name = p.name;
      std::size_t expected = 0;
      if (p.type == "gbellmf") {
        mf.type = MfType::kGbell;
        expected = 3;
      } else if (p.type == "gaussmf") {
        mf.type = MfType::kGauss;
        expected = 2;
      } else {
        throw FisError(
            source, p.entry->line, p.entry->column,
            fmt::format("membership function type '{}' is not supported (gbellmf, gaussmf)",
                        config::Excerpt(p.type)));
      }
      // Older toolbox files pad the parameters with zeros (a gbellmf of [a b c 0]); MATLAB's
      // evalmf reads the first ones. Only zeros are dropped: another surplus value may mean
      // something we would silently lose.
      const bool padded = p.params.size() > expected &&
                          std::all_of(p.params.begin() + static_cast<std::ptrdiff_t>(expected),
                                      p.params.end(), [](double v) { return v == 0.0; });
      if (p.params.size() != expected && !padded) {
        throw FisError(
            source, p.entry->line, p.entry->column,
            fmt::format("{} takes {} parameters, found {}{}", p.type, expected, p.params.size(),
                        p.params.size() > expected
                            ? " (only surplus zeros, as older files pad, are ignored)"
                            : ""));
      }
      if (padded && warnings != nullptr) {
        warnings->push_back(
            fmt::format("{}:{}:{}: {} takes {} parameters, found {}; the surplus zeros are ignored",
                        source, p.entry->line, p.entry->column, p.type, expected, p.params.size()));
      }
      p.params.resize(expected);
      if (p.params[0] == 0.0) {
        throw FisError(source, p.entry->line, p.entry->column,
                       fmt::format("{} has zero width", p.type));
      }
      mf.params = p.params;
      in.mfs.push_back(std::move(mf));
    }
    spec.inputs.push_back(std::move(in));
  }

  const Section& out = FindSection(sections, "output1", source, "Output1");
  spec.output.name =
      out.entries.count("name") != 0 ? NeedString(out, "name", source, "Name") : "output";
  std::tie(spec.output.range_min, spec.output.range_max) = NeedRange(out, source);
  const int num_out_mfs = NeedCount(out, "nummfs", source, "NumMFs", 1, 1000000);
  std::vector<ParsedMf> out_mfs;
  bool any_linear = false;
  for (int k = 1; k <= num_out_mfs; ++k) {
    ParsedMf p = ParseMf(out, k, source);
    if (p.type == "linear") {
      if (static_cast<int>(p.params.size()) != num_inputs + 1) {
        throw FisError(source, p.entry->line, p.entry->column,
                       fmt::format("a linear output takes {} parameters (one per input and a "
                                   "constant), found {}",
                                   num_inputs + 1, p.params.size()));
      }
      any_linear = true;
    } else if (p.type == "constant") {
      if (p.params.size() != 1) {
        throw FisError(
            source, p.entry->line, p.entry->column,
            fmt::format("a constant output takes 1 parameter, found {}", p.params.size()));
      }
    } else {
      throw FisError(source, p.entry->line, p.entry->column,
                     fmt::format("output membership function type '{}' is not supported "
                                 "(linear, constant)",
                                 config::Excerpt(p.type)));
    }
    out_mfs.push_back(std::move(p));
  }
  spec.order = any_linear ? Order::kFirst : Order::kZero;

  const Section& rules = FindSection(sections, "rules", source, "Rules");
  if (static_cast<int>(rules.rule_lines.size()) != num_rules) {
    throw FisError(
        source, rules.line, 1,
        fmt::format("[Rules] has {} rules, NumRules says {}", rules.rule_lines.size(), num_rules));
  }
  for (const Entry& line : rules.rule_lines) {
    Cursor c(source, line);
    Rule rule;
    for (int j = 0; j < num_inputs; ++j) {
      if (c.Peek() == ',')
        c.Fail(fmt::format("the rule tests {} inputs, the system has {}", j, num_inputs));
      const int k = c.Integer();
      if (k < 0) c.Fail("negated antecedents (NOT) are not supported");
      if (k > static_cast<int>(spec.inputs[static_cast<std::size_t>(j)].mfs.size())) {
        c.Fail(fmt::format("input {} has no MF {}", j + 1, k));
      }
      rule.antecedent.push_back(k == 0 ? Rule::kDontCare : k - 1);
    }
    c.Expect(',');
    const int o = c.Integer();
    if (o <= 0 || o > num_out_mfs) {
      c.Fail(
          fmt::format("the consequent must name an output MF in 1..{}, found {}", num_out_mfs, o));
    }
    c.Expect('(');
    const double weight = c.Number();
    if (weight != 1.0)
      c.Fail(fmt::format("rule weight {} is not supported (ANFIS rules weigh 1)", weight));
    c.Expect(')');
    c.Expect(':');
    const int connection = c.Integer();
    if (connection != 1) {
      c.Fail(connection == 2 ? "OR rules are not supported (ANFIS rules use AND)"
                             : fmt::format("unknown rule connection {} (1 = AND)", connection));
    }
    c.ExpectEnd();
    const ParsedMf& omf = out_mfs[static_cast<std::size_t>(o - 1)];
    if (spec.order == Order::kFirst) {
      if (omf.type == "linear") {
        rule.consequent = omf.params;
      } else {
        rule.consequent.assign(static_cast<std::size_t>(num_inputs) + 1, 0.0);
        rule.consequent.back() = omf.params[0];
      }
    } else {
      rule.consequent = omf.params;
    }
    rule.name = omf.name;
    spec.rules.push_back(std::move(rule));
  }
  try {
    return Model(spec);
  } catch (const AnfisError& e) {
    throw FisError(source, 0, 0, e.what());
  }
}

Model ReadFis(const std::filesystem::path& path, std::vector<std::string>* warnings) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FisError(path.string(), 0, 0, "cannot open the file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseFis(text.str(), path.string(), warnings);
}

std::string FormatFis(const Model& model) {
  const ModelSpec spec = model.ToSpec();
  const int n = model.num_inputs();
  std::string s;
  auto num = [](double v) { return fmt::format("{:.17g}", v); };
  auto vec = [&](const std::vector<double>& v) {
    std::string out = "[";
    for (std::size_t i = 0; i < v.size(); ++i) out += (i ? " " : "") + num(v[i]);
    return out + "]";
  };
  s += "[System]\n";
  s += fmt::format("Name='{}'\n", Sanitize(spec.name));
  s += "Type='sugeno'\nVersion=2.0\n";
  s += fmt::format("NumInputs={}\nNumOutputs=1\nNumRules={}\n", n, model.num_rules());
  s += "AndMethod='prod'\nOrMethod='probor'\nImpMethod='prod'\nAggMethod='sum'\n"
       "DefuzzMethod='wtaver'\n";
  for (int j = 0; j < n; ++j) {
    const InputVariable& in = spec.inputs[static_cast<std::size_t>(j)];
    s += fmt::format("\n[Input{}]\nName='{}'\nRange={}\nNumMFs={}\n", j + 1, Sanitize(in.name),
                     vec({in.range_min, in.range_max}), in.mfs.size());
    for (std::size_t k = 0; k < in.mfs.size(); ++k) {
      const MembershipFunction& mf = in.mfs[k];
      s += fmt::format("MF{}='{}':'{}',{}\n", k + 1, Sanitize(mf.name),
                       mf.type == MfType::kGbell ? "gbellmf" : "gaussmf", vec(mf.params));
    }
  }
  s += fmt::format("\n[Output1]\nName='{}'\nRange={}\nNumMFs={}\n", Sanitize(spec.output.name),
                   vec({spec.output.range_min, spec.output.range_max}), model.num_rules());
  for (std::size_t i = 0; i < spec.rules.size(); ++i) {
    const Rule& r = spec.rules[i];
    s += fmt::format("MF{}='{}':'{}',{}\n", i + 1, Sanitize(r.name),
                     spec.order == Order::kFirst ? "linear" : "constant", vec(r.consequent));
  }
  s += "\n[Rules]\n";
  for (std::size_t i = 0; i < spec.rules.size(); ++i) {
    std::string line;
    for (int k : spec.rules[i].antecedent)
      line += fmt::format("{} ", k == Rule::kDontCare ? 0 : k + 1);
    line.pop_back();
    s += fmt::format("{}, {} (1) : 1\n", line, i + 1);
  }
  return s;
}

void WriteFis(const std::filesystem::path& path, const Model& model) {
  files::WriteFileAtomically(path, FormatFis(model));
}

}  // namespace cubreach::anfis
