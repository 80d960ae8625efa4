#include "core/config_schema.h"

#include <gtest/gtest.h>

#include <optional>
#include <string>
#include <vector>

#include "core/config_checks.h"

namespace cubreach::config {
namespace {

enum class Color { kRed, kGreen };

struct Inner {
  double gain{1.0};
  std::vector<int> cpus{};
  std::array<double, 3> offset{0, 0, 0};
  std::optional<double> limit{};
};

struct Outer {
  std::string name{"default"};
  int count{3};
  bool enabled{false};
  Color color{Color::kRed};
  Inner inner{};
  double lo{0.0};
  double hi{1.0};
  std::map<std::string, Inner> named{};
};

struct WithRequired {
  std::string id{};
  int value{0};
};

struct Sized {
  std::vector<int> values{};
  std::map<std::string, int> named{};
};

// Tunables: a base of what may change at run time, included at its derived struct's level.
struct Gains {
  double kp{1.0};
  double ki{0.0};
};
struct Stage {
  double rate{1.0};  // tunable
  int size{2};       // not
};
struct Rig : Gains {
  int id{0};
  Stage stage{};
  std::vector<Inner> parts{};  // tunable as a whole
};

}  // namespace

template <>
struct EnumNames<Color> {
  static constexpr std::array<std::pair<Color, std::string_view>, 2> kNames{
      {{Color::kRed, "red"}, {Color::kGreen, "green"}}};
};
template <>
struct Schema<Inner> {
  static void Describe(Fields<Inner>* f) {
    f->Add("gain", &Inner::gain, "A gain", Range{0.0, 10.0});
    f->Add("cpus", &Inner::cpus, "CPUs", EachInRange{0, 7});
    f->Add("offset", &Inner::offset, "Offset [m]");
    f->Add("limit", &Inner::limit, "Optional limit", Positive{});
  }
};
template <>
struct Schema<Outer> {
  static void Describe(Fields<Outer>* f) {
    f->Add("name", &Outer::name, "Name", NonEmpty{});
    f->Add("count", &Outer::count, "Count", Range{0, 100});
    f->Add("enabled", &Outer::enabled, "Enabled");
    f->Add("color", &Outer::color, "Colour");
    f->Add("inner", &Outer::inner, "Inner section");
    f->Add("lo", &Outer::lo, "Low bound");
    f->Add("hi", &Outer::hi, "High bound");
    f->Add("named", &Outer::named, "Named inner sections");
    f->Validate([](const Outer& o) -> std::optional<Problem> {
      if (o.lo < o.hi) return std::nullopt;
      return Problem{"hi", "expected hi > lo"};
    });
  }
};
template <>
struct Schema<Sized> {
  static void Describe(Fields<Sized>* f) {
    f->Add("values", &Sized::values, "Values", MaxSize{3, "three slots"});
    f->Add("named", &Sized::named, "Named values", MaxSize{2, "two names"});
  }
};
template <>
struct Schema<Gains> {
  static void Describe(Fields<Gains>* f) {
    f->Add("kp", &Gains::kp, "Proportional gain", Positive{});
    f->Add("ki", &Gains::ki, "Integral gain");
    f->Validate([](const Gains& g) -> std::optional<Problem> {
      if (g.ki <= g.kp) return std::nullopt;
      return Problem{"ki", "expected ki <= kp"};
    });
  }
};
template <>
struct Schema<Stage> {
  static void Describe(Fields<Stage>* f) {
    f->Add("rate", &Stage::rate, "Rate", Tunable{}, Positive{});
    f->Add("size", &Stage::size, "Size");
  }
};
template <>
struct Schema<Rig> {
  static void Describe(Fields<Rig>* f) {
    f->Add("id", &Rig::id, "Identifier");
    f->Include<Gains>(Tunable{});
    f->Add("stage", &Rig::stage, "A stage");
    f->Add("parts", &Rig::parts, "Parts", Tunable{});
  }
};
template <>
struct Schema<WithRequired> {
  static void Describe(Fields<WithRequired>* f) {
    f->Add("id", &WithRequired::id, "Identifier", Required{});
    f->Add("value", &WithRequired::value, "Value");
  }
};

namespace {

TEST(ConfigSchema, DefaultsWhenKeysAreAbsent) {
  const Outer o = LoadString<Outer>("count: 5\n", "t.yaml");
  EXPECT_EQ(o.count, 5);
  EXPECT_EQ(o.name, "default");
  EXPECT_DOUBLE_EQ(o.inner.gain, 1.0);
  EXPECT_FALSE(o.inner.limit.has_value());
}

TEST(ConfigSchema, LoadsEveryKindOfValue) {
  const Outer o = LoadString<Outer>(R"(
name: arm
count: 7
enabled: true
color: green
inner: {gain: 2.5, cpus: [0, 3], offset: [0.1, -0.2, 3e-3], limit: 4}
lo: -1
hi: 2
named:
  a: {gain: 3}
  b: {}
)",
                                    "t.yaml");
  EXPECT_EQ(o.name, "arm");
  EXPECT_EQ(o.count, 7);
  EXPECT_TRUE(o.enabled);
  EXPECT_EQ(o.color, Color::kGreen);
  EXPECT_DOUBLE_EQ(o.inner.gain, 2.5);
  EXPECT_EQ(o.inner.cpus, (std::vector<int>{0, 3}));
  EXPECT_DOUBLE_EQ(o.inner.offset[2], 3e-3);
  ASSERT_TRUE(o.inner.limit.has_value());
  EXPECT_DOUBLE_EQ(*o.inner.limit, 4.0);
  ASSERT_EQ(o.named.size(), 2u);
  EXPECT_DOUBLE_EQ(o.named.at("a").gain, 3.0);
  EXPECT_DOUBLE_EQ(o.named.at("b").gain, 1.0);
}

// An error quotes a short, escaped excerpt of a bad value or key, never the whole input (a
// 50 MB value gave a 52 MB error line).
TEST(ConfigSchema, ErrorsQuoteAShortEscapedExcerptOfWhatWasWrong) {
  // (A YAML key is at most 1024 characters.)
  for (const auto& [yaml, length] :
       {std::pair{"count: " + std::string(1 << 20, 'x') + "\n", std::string("(1048576 bytes)")},
        std::pair{std::string(1000, 'k') + ": 1\n", std::string("(1000 bytes)")}}) {
    try {
      (void)LoadString<Outer>(yaml, "big.yaml");
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      const std::string what = e.what();
      EXPECT_LT(what.size(), 600u) << what.substr(0, 600);
      EXPECT_NE(what.find(length), std::string::npos) << what.substr(0, 600);
    }
  }
  EXPECT_EQ(Excerpt("ab\x01\xff"), "ab\\x01\\xFF");
  EXPECT_EQ(Excerpt("short"), "short");
  EXPECT_EQ(Excerpt("abcdef", 3), "abc… (6 bytes)");
}

TEST(ConfigSchema, DumpReadsBackToTheSameValues) {
  Outer o;
  o.name = "x";
  o.inner.gain = 0.1 + 0.2;  // not representable exactly: must still round-trip
  o.inner.limit = 1e-9;
  o.named["k"].cpus = {1, 2};
  const Outer back = LoadString<Outer>(ToYaml(o), "dump.yaml");
  EXPECT_EQ(back.name, "x");
  EXPECT_EQ(back.inner.gain, o.inner.gain);
  EXPECT_EQ(back.inner.limit, o.inner.limit);
  EXPECT_EQ(back.named.at("k").cpus, o.named.at("k").cpus);
}

TEST(ConfigSchema, DocumentsEveryKeyWithItsDefault) {
  const std::string doc = DocumentDefaults<Outer>();
  EXPECT_NE(doc.find("# A gain (a number)\n  gain: 1\n"), std::string::npos) << doc;
  EXPECT_NE(doc.find("color: red"), std::string::npos) << doc;
  EXPECT_NE(doc.find("one of: red, green"), std::string::npos) << doc;
}

/// One malformed document and what the error must say about it.
struct BadCase {
  const char* what;
  const char* yaml;
  int line;
  int column;
  const char* key;
  const char* message;  // a part of the message
};

// Test names show the case, not its bytes.
void PrintTo(const BadCase& c, std::ostream* os) { *os << c.what; }

class BadConfig : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadConfig, NamesFileLineColumnKeyAndExpectation) {
  const BadCase& c = GetParam();
  try {
    (void)LoadString<Outer>(c.yaml, "bad.yaml");
    FAIL() << c.what << ": no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "bad.yaml");
    EXPECT_EQ(e.line(), c.line) << e.what();
    EXPECT_EQ(e.column(), c.column) << e.what();
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_NE(e.message().find(c.message), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.yaml:"), std::string::npos);
  }
}

INSTANTIATE_TEST_SUITE_P(
    TenKindsAndMore, BadConfig,
    ::testing::Values(
        BadCase{"syntax", "count: [1, 2\n", 2, 1, "", "YAML syntax error"},
        BadCase{"unknown key", "count: 1\ncuont: 2\n", 2, 1, "cuont",
                "unknown key 'cuont'; expected one of: name, count"},
        BadCase{"unknown nested key", "inner:\n  gian: 2\n", 2, 3, "inner.gian",
                "unknown key 'gian'"},
        BadCase{"wrong type", "count: many\n", 1, 8, "count", "expected an integer, got 'many'"},
        BadCase{"fraction for integer", "count: 2.5\n", 1, 8, "count", "expected an integer"},
        BadCase{"out of range", "count: 101\n", 1, 8, "count",
                "expected a value in [0, 100], got 101"},
        BadCase{"bad enum", "color: blue\n", 1, 8, "color",
                "expected one of: red, green, got 'blue'"},
        BadCase{"duplicate key", "count: 1\ncount: 2\n", 2, 1, "count", "duplicate key"},
        BadCase{"mapping for scalar", "count: {a: 1}\n", 1, 8, "count",
                "expected an integer, got a mapping"},
        BadCase{"scalar for mapping", "inner: 3\n", 1, 8, "inner",
                "expected a mapping with keys gain, cpus, offset, limit, got '3'"},
        BadCase{"bad list element", "inner: {cpus: [1, x]}\n", 1, 19, "inner.cpus[1]",
                "expected an integer, got 'x'"},
        BadCase{"list element out of range", "inner: {cpus: [1, 9]}\n", 1, 15, "inner.cpus",
                "element 1 is 9"},
        BadCase{"wrong array length", "inner: {offset: [1, 2]}\n", 1, 17, "inner.offset",
                "a list of exactly 3"},
        BadCase{"not finite", "inner: {gain: .nan}\n", 1, 15, "inner.gain",
                "expected a number, got '.nan'"},
        BadCase{"bad boolean", "enabled: yes\n", 1, 10, "enabled",
                "expected a boolean (true or false), got 'yes'"},
        BadCase{"empty value", "name:\n", 1, 6, "name", "expected a string, got nothing"},
        BadCase{"check on a string", "name: ''\n", 1, 7, "name", "expected a non-empty value"},
        BadCase{"optional value check", "inner: {limit: -1}\n", 1, 16, "inner.limit",
                "expected a value > 0"},
        BadCase{"cross-field", "lo: 2\nhi: 1\n", 2, 5, "hi", "expected hi > lo"},
        BadCase{"map entry error", "named:\n  a: {gain: 11}\n", 2, 13, "named.a.gain",
                "expected a value in [0, 10]"},
        BadCase{"integer too large", "count: 99999999999\n", 1, 8, "count", "does not fit"},
        BadCase{"top level not a mapping", "- 1\n- 2\n", 1, 1, "", "expected a mapping"}));

TEST(ConfigSchema, MaxSizeRefusesAListOrMappingPastItsBoundAndSaysWhy) {
  const Sized at_bound = LoadString<Sized>("values: [1, 2, 3]\nnamed: {a: 1, b: 2}\n", "s.yaml");
  EXPECT_EQ(at_bound.values.size(), 3u);
  EXPECT_EQ(at_bound.named.size(), 2u);
  try {
    (void)LoadString<Sized>("named: {}\nvalues: [1, 2, 3, 4]\n", "s.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "s.yaml");
    EXPECT_EQ(e.line(), 2);
    EXPECT_EQ(e.key(), "values");
    EXPECT_EQ(e.message(), "expected at most 3 entries (three slots), got 4") << e.what();
  }
  try {
    (void)LoadString<Sized>("named: {a: 1, b: 2, c: 3}\n", "s.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "named");
    EXPECT_EQ(e.message(), "expected at most 2 entries (two names), got 3") << e.what();
  }
}

TEST(ConfigSchema, TunableMarksSayWhichKeysAreTunableBelowSectionsAndInLists) {
  for (const char* key : {"kp", "ki", "stage.rate", "parts", "parts[1]", "parts[1].gain"}) {
    EXPECT_TRUE(IsTunableKey<Rig>(key)) << key;
  }
  for (const char* key : {"id", "stage", "stage.size", "id[0]", "nope", ""}) {
    EXPECT_FALSE(IsTunableKey<Rig>(key)) << key;
  }
}

TEST(ConfigSchema, CopyTunablesCopiesTheMarkedFieldsAndKeepsTheRest) {
  Rig from;
  from.kp = 5.0;
  from.ki = 2.0;
  from.id = 7;
  from.stage = {3.0, 9};
  from.parts = {Inner{}, Inner{}};
  from.parts[1].gain = 4.0;
  Rig to;
  CopyTunables(from, &to);
  EXPECT_EQ(to.kp, 5.0);
  EXPECT_EQ(to.ki, 2.0);
  EXPECT_EQ(to.stage.rate, 3.0);
  ASSERT_EQ(to.parts.size(), 2u);
  EXPECT_EQ(to.parts[1].gain, 4.0);
  EXPECT_EQ(to.id, 0) << "not tunable";
  EXPECT_EQ(to.stage.size, 2) << "not tunable";
}

TEST(ConfigSchema, AnIncludedBaseLoadsChecksAndDumpsAtItsDerivedStructsLevel) {
  const Rig rig = LoadString<Rig>("id: 1\nkp: 3\nki: 2\n", "rig.yaml");
  EXPECT_EQ(rig.kp, 3.0);
  EXPECT_EQ(rig.ki, 2.0);
  const YAML::Node dump = Codec<Rig>::Dump(rig);
  EXPECT_EQ(dump["kp"].Scalar(), "3");
  EXPECT_EQ(LoadString<Rig>(ToYaml(rig), "again.yaml").ki, 2.0);
  try {
    (void)LoadString<Rig>("kp: -1\n", "rig.yaml");
    ADD_FAILURE() << "a negative kp loaded";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "kp");
  }
  try {
    (void)LoadString<Rig>("kp: 1\nki: 2\n", "rig.yaml");
    ADD_FAILURE() << "the base's cross-field check did not run";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "ki");
  }
}

TEST(ConfigSchema, MissingRequiredKeyIsNamed) {
  try {
    (void)LoadString<WithRequired>("value: 1\n", "req.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 1);
    EXPECT_NE(e.message().find("missing required key 'id'"), std::string::npos) << e.what();
  }
}

TEST(ConfigSchema, EmptyDocumentAndMissingFileAreErrors) {
  EXPECT_THROW((void)LoadString<Outer>("", "empty.yaml"), ConfigError);
  EXPECT_THROW((void)LoadString<Outer>("# only a comment\n", "empty.yaml"), ConfigError);
  try {
    (void)LoadFile<Outer>("/nonexistent/cubreach.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/cubreach.yaml");
    EXPECT_NE(e.message().find("cannot open"), std::string::npos);
  }
}

TEST(ConfigSchema, SectionIsLoadedLaterWithItsOwnLocation) {
  struct Holder {
    Section section{};
  };
  YAML::Node root = ParseYaml("a:\n  b:\n    gain: 20\n", "s.yaml");
  Context ctx("s.yaml");
  Section s;
  ctx.Push("a");
  ctx.Push("b");
  Codec<Section>::Load(root["a"]["b"], &s, &ctx);
  try {
    (void)LoadSection<Inner>(s);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "a.b.gain");
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.column(), 11);
  }
}

// Issue 16: a million-entry list (a 2 MB file; 16 MiB files are read) took 1.3 GB and 90 s
// before the schema saw it, as yaml-cpp built every node first. A list over 4096 entries is
// refused while the document is read, at the entry past the bound, naming the list.
TEST(ConfigSchema, AHugeListIsRefusedAtTheEntryPastTheBoundBeforeTheDocumentIsBuilt) {
  std::string text = "realtime:\n  cpu_affinity:\n";
  text.reserve(8u << 20);
  for (int i = 0; i < 1000000; ++i) text += "    - 0\n";
  ASSERT_LT(text.size(), kMaxYamlFileBytes);
  try {
    (void)ParseYaml(text, "big.yaml");
    FAIL() << "a million-entry list was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "big.yaml");
    EXPECT_EQ(e.key(), "realtime.cpu_affinity");
    EXPECT_EQ(e.line(), 2 + 4097) << "refused at the 4097th entry, where the reading stopped";
    EXPECT_NE(e.message().find("more than 4096 entries in one list"), std::string::npos)
        << e.what();
  }
  // A flow list and a mapping are bounded alike; 4096 entries are read.
  std::string flow = "a: [0";
  for (int i = 1; i < 4096; ++i) flow += ",0";
  EXPECT_EQ(ParseYaml(flow + "]\n", "flow.yaml")["a"].size(), 4096u);
  try {
    (void)ParseYaml("b: {x: 1}\na:\n  - " + flow + ",0]\n", "flow.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "a[0].a") << e.what();
  }
  std::string map = "m:\n";
  for (int i = 0; i < 5000; ++i) map += "  k" + std::to_string(i) + ": 1\n";
  try {
    (void)ParseYaml(map, "map.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "m");
    EXPECT_EQ(e.line(), 2 + 4096);
    EXPECT_NE(e.message().find("in one mapping"), std::string::npos) << e.what();
  }
}

// Lists within the bound, but so many of them that the document would be huge.
TEST(ConfigSchema, ADocumentOfTooManyNodesIsRefused) {
  std::string text;
  std::string row = "[0";
  for (int i = 1; i < 1000; ++i) row += ",0";
  row += "]";
  for (int i = 0; i < 300; ++i) text += "k" + std::to_string(i) + ": " + row + "\n";
  try {
    (void)ParseYaml(text, "many.yaml");
    FAIL() << "300000 nodes were accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(e.message().find("more than 262144 nodes"), std::string::npos) << e.what();
    EXPECT_GT(e.line(), 200);
  }
}

}  // namespace
}  // namespace cubreach::config
