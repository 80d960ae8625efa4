// The babbling dataset file: round trip, durable appends, resume after an interruption (a torn
// last record), header checks on resume, atomic creation, located errors for bad input, and the
// coverage summary.

#include "control/dataset.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace cubreach::control {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

DatasetHeader TestHeader() {
  DatasetHeader h;
  h.robot = "test";
  h.joint_names = {"r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw",
                   "r_elbow",          "r_wrist_prosup",  "r_wrist_pitch"};
  h.held_joint = {"r_wrist_yaw", 0.0873};
  h.head_rad = {-0.55, 0.0, -0.28, -0.43, 0.0, 0.19};
  h.markers = {{"palm", {0.0, 0.0, -0.003}},
               {"back", {-0.01, 0.0, -0.047}},
               {"fingertips", {0.095, 0.0, -0.025}},
               {"thumb_side", {0.0, -0.038, -0.025}},
               {"little_side", {0.0, 0.038, -0.025}}};
  return h;
}

Capture TestCapture(std::int64_t pose) {
  Capture c;
  c.pose = pose;
  c.num_markers = 5;
  for (int j = 0; j < kNumModelJoints; ++j) c.q[static_cast<std::size_t>(j)] = 0.1 * j + 0.01 * static_cast<double>(pose);
  for (int m = 0; m < 5; ++m) {
    auto& mc = c.markers[static_cast<std::size_t>(m)];
    mc.seen = {m != 1, m != 2};  // marker 1 only in the right eye, marker 2 only in the left
    mc.u_px = {100.0 + m + 0.123456789 * static_cast<double>(pose), 90.0 + m};
    mc.v_px = {50.5 + m, 60.25 + m / 3.0};
  }
  c.markers[4].seen = {false, false};  // not seen at all: no observation
  return c;
}

class DatasetFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cubreach_dataset_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  void Write(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary);
    out << text;
  }
  fs::path dir_;
};

TEST(DatasetTest, CaptureBecomesOneObservationPerSeenMarker) {
  BabblingDataset d(TestHeader());
  d.Add(TestCapture(3));
  ASSERT_EQ(d.observations().size(), 4u);
  const Observation& o = d.observations()[1];
  EXPECT_EQ(o.marker, 1);
  EXPECT_FALSE(o.seen[0]);
  EXPECT_TRUE(o.seen[1]);
  EXPECT_EQ(o.s[0], 0.0);  // the unseen eye's coordinates are 0
  EXPECT_EQ(o.s[2], 91.0);
  EXPECT_EQ(o.p_hand_m, TestHeader().markers[1].p_hand_m);
  EXPECT_EQ(d.num_poses(), 1);
  EXPECT_EQ(d.next_pose(), 4);
}

TEST(DatasetTest, TextRoundTripIsExact) {
  BabblingDataset d(TestHeader(), "mem");
  for (int p = 0; p < 5; ++p) d.Add(TestCapture(p));
  const std::string text = d.ToText();
  const BabblingDataset back = ParseBabblingDataset(text, "mem");
  EXPECT_FALSE(back.header().Difference(d.header(), 0.0).has_value());
  ASSERT_EQ(back.observations().size(), d.observations().size());
  for (std::size_t i = 0; i < d.observations().size(); ++i) {
    const Observation& a = d.observations()[i];
    const Observation& b = back.observations()[i];
    EXPECT_EQ(a.pose, b.pose);
    EXPECT_EQ(a.marker, b.marker);
    EXPECT_EQ(a.seen, b.seen);
    EXPECT_EQ(a.q, b.q);  // bit-exact: shortest round-trip formatting
    EXPECT_EQ(a.s, b.s);
  }
  EXPECT_EQ(back.Hash(), d.Hash());
  EXPECT_TRUE(back.warnings().empty());
}

// A row may carry numbers for an eye that did not see the marker (an older writer, a hand edit):
// they load as 0, so that the dataset hashes as it writes and a round trip keeps its hash. Found by
// the control_dataset fuzzer.
TEST(DatasetTest, AnUnseenEyesNumbersLoadAsZero) {
  BabblingDataset d(TestHeader(), "mem");
  d.Add(TestCapture(0));
  std::string text = d.ToText();
  // Marker 1 is seen by the right eye only: put numbers in its left-eye columns.
  const std::string row_start = "\n0 1 2 ";
  const std::size_t at = text.find(row_start);
  ASSERT_NE(at, std::string::npos);
  std::size_t field = at + 1;
  for (int f = 0; f < 12; ++f) field = text.find(' ', field) + 1;  // to u_left
  const std::size_t field_end = text.find(' ', text.find(' ', field) + 1);
  text.replace(field, field_end - field, "123.5 77.25");
  const BabblingDataset loaded = ParseBabblingDataset(text, "edited");
  const Observation& o = loaded.observations()[1];
  ASSERT_EQ(o.marker, 1);
  EXPECT_EQ(o.s[0], 0.0);
  EXPECT_EQ(o.s[1], 0.0);
  EXPECT_EQ(loaded.Hash(), d.Hash());
  EXPECT_EQ(ParseBabblingDataset(loaded.ToText(), "again").Hash(), loaded.Hash());

  Observation added = o;
  added.s[0] = 5.0;  // the same through Add()
  BabblingDataset by_hand(TestHeader(), "mem");
  by_hand.Add(added);
  EXPECT_EQ(by_hand.observations()[0].s[0], 0.0);
}

TEST(DatasetTest, HashChangesWithTheData) {
  BabblingDataset a(TestHeader());
  a.Add(TestCapture(0));
  BabblingDataset b(TestHeader());
  Capture c = TestCapture(0);
  c.markers[0].u_px[0] += 1e-9;
  b.Add(c);
  EXPECT_NE(a.Hash(), b.Hash());
}

TEST(DatasetTest, RejectsMalformedCaptures) {
  BabblingDataset d(TestHeader());
  Capture c = TestCapture(0);
  c.num_markers = 4;
  EXPECT_THROW(d.Add(c), std::invalid_argument);
  c = TestCapture(0);
  c.q[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(d.Add(c), std::invalid_argument);
  DatasetHeader h = TestHeader();
  h.joint_names.pop_back();
  EXPECT_THROW(BabblingDataset{h}, std::invalid_argument);
}

TEST_F(DatasetFileTest, WriterCreatesAppendsAndResumes) {
  const fs::path file = dir_ / "babble.dat";
  {
    DatasetWriter w(file, TestHeader());
    EXPECT_FALSE(w.resumed());
    EXPECT_EQ(w.next_pose(), 0);
    const std::string created = Read(file);
    EXPECT_THAT(created, HasSubstr("# format: cubreach-babbling-dataset"));
    EXPECT_THAT(created, HasSubstr("# end-header\n"));
    w.Append(TestCapture(0));
    const Capture two[2] = {TestCapture(1), TestCapture(2)};
    w.Append(two);
    EXPECT_EQ(w.next_pose(), 3);
    EXPECT_EQ(w.dataset().observations().size(), 12u);
  }
  // Nothing but the file itself is left in the folder (no temporaries).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
  {
    DatasetWriter w(file, TestHeader());
    EXPECT_TRUE(w.resumed());
    EXPECT_EQ(w.next_pose(), 3);
    EXPECT_EQ(w.dataset().observations().size(), 12u);
    w.Append(TestCapture(3));
  }
  const BabblingDataset all = LoadBabblingDataset(file);
  EXPECT_EQ(all.observations().size(), 16u);
  EXPECT_EQ(all.num_poses(), 4);
  EXPECT_TRUE(all.warnings().empty());
  // Observation lines carry their line numbers.
  EXPECT_GT(all.observations().front().line, 10);
}

TEST_F(DatasetFileTest, InterruptedAppendKeepsEverythingBeforeIt) {
  const fs::path file = dir_ / "babble.dat";
  {
    DatasetWriter w(file, TestHeader());
    for (int p = 0; p < 3; ++p) w.Append(TestCapture(p));
  }
  // Simulate a crash half-way through writing the next record: a prefix without its newline.
  std::string text = Read(file);
  const std::size_t full = text.size();
  BabblingDataset extra(TestHeader());
  extra.Add(TestCapture(3));
  const std::string record = BabblingDataset::FormatObservations(extra.observations());
  Write(file, text + record.substr(0, record.size() / 2 + 3));

  const BabblingDataset torn = LoadBabblingDataset(file);
  EXPECT_EQ(torn.observations().size(), 12u);  // the three complete poses
  ASSERT_EQ(torn.warnings().size(), 1u);
  EXPECT_THAT(torn.warnings()[0], HasSubstr("interrupted write"));
  EXPECT_THAT(torn.warnings()[0], HasSubstr(file.string() + ":"));

  // Resuming removes the torn record and continues after the last complete pose.
  {
    DatasetWriter w(file, TestHeader());
    EXPECT_TRUE(w.resumed());
    EXPECT_EQ(w.next_pose(), 3);
    EXPECT_EQ(Read(file).size(), full);
    w.Append(TestCapture(3));
  }
  const BabblingDataset resumed = LoadBabblingDataset(file);
  EXPECT_EQ(resumed.observations().size(), 16u);
  EXPECT_TRUE(resumed.warnings().empty());
}

TEST_F(DatasetFileTest, ResumeRefusesAnotherSetUp) {
  const fs::path file = dir_ / "babble.dat";
  { DatasetWriter w(file, TestHeader()); w.Append(TestCapture(0)); }
  const std::string before = Read(file);
  DatasetHeader other = TestHeader();
  other.head_rad[0] += 0.01;
  try {
    DatasetWriter w(file, other);
    FAIL() << "resumed with another head pose";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot resume"));
    EXPECT_THAT(e.what(), HasSubstr("head joint 0"));
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
  }
  DatasetHeader moved = TestHeader();
  moved.markers[2].p_hand_m[0] = 0.09;
  EXPECT_THROW(DatasetWriter(file, moved), std::runtime_error);
  DatasetHeader head_moving = TestHeader();
  head_moving.SetHeadMoves(true);
  try {
    DatasetWriter w(file, head_moving);
    FAIL() << "resumed a held-head file with the head moving";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("the head held vs moving"));
  }
  EXPECT_EQ(Read(file), before);  // untouched
}

TEST_F(DatasetFileTest, AMovingHeadIsWrittenWithEveryRowAndResumed) {
  const fs::path file = dir_ / "babble-head.dat";
  DatasetHeader header = TestHeader();
  header.SetHeadMoves(true);
  Capture c0 = TestCapture(0), c1 = TestCapture(1);
  c0.head = header.head_rad;
  c1.head = header.head_rad;
  c1.head[2] += 0.1;
  { DatasetWriter w(file, header); w.Append(c0); }
  {
    DatasetWriter w(file, header);  // resumes
    EXPECT_TRUE(w.resumed());
    w.Append(c1);
  }
  const BabblingDataset d = LoadBabblingDataset(file);
  EXPECT_EQ(d.header().version, 2);
  ASSERT_FALSE(d.observations().empty());
  EXPECT_EQ(d.observations().front().head, header.head_rad);
  EXPECT_NEAR(d.observations().back().head[2], header.head_rad[2] + 0.1, 1e-12);
  // A version-2 row without its head columns is located.
  std::string text = Read(file);
  const std::size_t last = text.rfind(' ', text.size() - 2);
  text = text.substr(0, last) + "\n";
  try {
    ParseBabblingDataset(text, "cut.dat");
    FAIL() << "a row without its last column was read";
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cut.dat:"));
  }
  // The version says which columns there are.
  DatasetHeader mixed = TestHeader();
  mixed.version = 2;
  EXPECT_THROW(mixed.Validate(), std::invalid_argument);
}

TEST_F(DatasetFileTest, SaveIsAtomicAndLoadable) {
  const fs::path file = dir_ / "saved.dat";
  BabblingDataset d(TestHeader());
  for (int p = 0; p < 4; ++p) d.Add(TestCapture(p));
  SaveBabblingDataset(file, d);
  SaveBabblingDataset(file, d);  // replacing an existing file
  EXPECT_EQ(LoadBabblingDataset(file).Hash(), d.Hash());
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
}

// Bad input: every error names the file, line and column.
struct BadCase {
  const char* name;
  std::string text;
  std::string location;  // "LINE:COLUMN:" after the source name
  const char* message;
};

// Test names show the case, not its bytes.
void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

class DatasetBadInputTest : public ::testing::TestWithParam<BadCase> {};

std::string GoodText() {
  BabblingDataset d(TestHeader());
  d.Add(TestCapture(0));
  return d.ToText();
}

// The text with line `line` (1-based) replaced.
std::string ReplaceLine(const std::string& text, int line, const std::string& replacement) {
  std::istringstream in(text);
  std::string out, l;
  for (int i = 1; std::getline(in, l); ++i) out += (i == line ? replacement : l) + "\n";
  return out;
}

int HeaderLines() {
  std::istringstream in(GoodText());
  std::string l;
  int n = 0;
  while (std::getline(in, l)) {
    ++n;
    if (l == "# end-header") return n;
  }
  return 0;
}

TEST_P(DatasetBadInputTest, NamesFileLineAndColumn) {
  const BadCase& c = GetParam();
  try {
    ParseBabblingDataset(c.text, "bad.dat");
    FAIL() << "accepted: " << c.name;
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr(std::string("bad.dat:") + c.location)) << c.name;
    EXPECT_THAT(e.what(), HasSubstr(c.message)) << c.name;
  }
}

std::vector<BadCase> BadCases() {
  const std::string good = GoodText();
  const int h = HeaderLines();
  const int row = h + 1;  // the first observation
  std::vector<BadCase> cases;
  auto rowloc = [&](int col) { return std::to_string(row) + ":" + std::to_string(col); };
  auto add = [&](const char* name, std::string text, const std::string& loc, const char* msg) {
    cases.push_back({name, std::move(text), loc + ":", msg});
  };
  add("empty file", "", "1:1", "empty file");
  add("not a dataset", "1 2 3\n", "1:1", "not a babbling dataset");
  add("no end of header", "# format: cubreach-babbling-dataset\n# version: 1\n", "2:1",
      "without '# end-header'");
  add("wrong format", ReplaceLine(good, 1, "# format: something-else"), "1:11",
      "expected 'cubreach-babbling-dataset'");
  add("unknown header key", ReplaceLine(good, 3, "# colour: red"), "3:3", "unknown key 'colour'");
  add("junk in a row", ReplaceLine(good, row, "0 0 3 0.1 x 0.3 0.4 0.5 0.6 0 0 -0.003 1 2 3 4"),
      rowloc(11), "");
  add("NaN in a row", ReplaceLine(good, row, "0 0 3 0.1 0.2 nan 0.4 0.5 0.6 0 0 -0.003 1 2 3 4"),
      rowloc(15), "");
  add("short row", ReplaceLine(good, row, "0 0 3 0.1 0.2 0.3"), rowloc(18), "expected 16");  // at the missing column
  add("unknown marker", ReplaceLine(good, row, "0 7 3 0.1 0.2 0.3 0.4 0.5 0.6 0 0 -0.003 1 2 3 4"),
      rowloc(3), "the marker index");
  add("bad eyes code", ReplaceLine(good, row, "0 0 4 0.1 0.2 0.3 0.4 0.5 0.6 0 0 -0.003 1 2 3 4"),
      rowloc(5), "eyes");
  add("fractional pose", ReplaceLine(good, row, "0.5 0 3 0.1 0.2 0.3 0.4 0.5 0.6 0 0 -0.003 1 2 3 4"),
      rowloc(1), "pose index");
  add("marker position disagrees",
      ReplaceLine(good, row, "0 0 3 0.1 0.2 0.3 0.4 0.5 0.6 0 0.01 -0.003 1 2 3 4"), rowloc(33),
      "in the header");
  {
    // A name the header's YAML would write back as another (escaped, or its bytes replaced).
    std::string text = good;
    const std::size_t at = text.find("  - name: ");  // npos: insert throws, the suite fails
    text.insert(at + std::string("  - name: ").size() + 1, "\xff\xff\x01");
    add("marker name not printable", text, "1:1", "not printable ASCII");
  }
  add("duplicate observation",
      good + "0 0 3 0.1 0.2 0.3 0.4 0.5 0.6 0 0 -0.003 1 2 3 4\n", std::to_string(row + 4) + ":1",
      "twice");
  return cases;
}

INSTANTIATE_TEST_SUITE_P(All, DatasetBadInputTest, ::testing::ValuesIn(BadCases()),
                         [](const ::testing::TestParamInfo<BadCase>& p) {
                           std::string n = p.param.name;
                           for (char& ch : n) {
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           }
                           return n;
                         });

TEST_F(DatasetFileTest, MissingFileIsNamed) {
  try {
    LoadBabblingDataset(dir_ / "nope.dat");
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("nope.dat"));
    EXPECT_THAT(e.what(), HasSubstr("cannot open"));
  }
}

TEST(CoverageTest, MeasuresJointAndImageCoverage) {
  BabblingDataset d(TestHeader());
  // Poses on a 3-level grid in joints 0 and 1 only: 9 of the 3^6 box cells.
  std::int64_t pose = 0;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      Capture c = TestCapture(pose++);
      c.q = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
      c.q[0] = (a + 0.5) / 3.0;
      c.q[1] = (b + 0.5) / 3.0;
      for (int m = 0; m < 5; ++m) {
        c.markers[static_cast<std::size_t>(m)].seen = {true, false};
        c.markers[static_cast<std::size_t>(m)].u_px = {10.0 + 40.0 * a, 0.0};
        c.markers[static_cast<std::size_t>(m)].v_px = {10.0 + 40.0 * b, 0.0};
      }
      d.Add(c);
    }
  }
  const std::vector<double> lo(6, 0.0), hi(6, 1.0);
  const CoverageSummary s = SummarizeCoverage(d, lo, hi, 20.0);
  EXPECT_EQ(s.poses, 9);
  EXPECT_EQ(s.observations, 45);
  EXPECT_NEAR(s.box_cell_fraction, 9.0 / 729.0, 1e-12);
  EXPECT_NEAR(s.joints[0].span_fraction, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.joints[0].bin_fraction, 0.3, 1e-12);  // bins 1, 5, 8 of 10
  EXPECT_EQ(s.joints[2].span_fraction, 0.0);
  EXPECT_EQ(s.eyes[0].observations, 45);
  EXPECT_EQ(s.eyes[1].observations, 0);
  EXPECT_NEAR(s.eyes[0].cell_fraction, 9.0 / (16 * 12), 1e-12);  // 320×240 in 20 px cells
  EXPECT_EQ(s.per_marker[3][0], 9);
  EXPECT_THAT(s.ToText(), HasSubstr("9 poses"));
}

}  // namespace
}  // namespace cubreach::control
