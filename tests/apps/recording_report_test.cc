// The report of a cubreachd recording, on recordings written here: the plots' series are
// decimated to a bound that does not grow with the recording and keep its extremes; a table
// cut short or with a malformed row is reported (with the line) and the rest still plotted;
// the errors' RMS is over the features that have a target. (The daemon's own recordings and
// their report: tests/daemon.)

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>

#include <fmt/format.h>

#include "apps/common/decimate.h"
#include "apps/common/report.h"
#include "apps/cubreachd/mcap_recording.h"
#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tsv.h"

namespace cubreach::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test_support::ReadText;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

fs::path TempDir(const std::string& name) {
  return test_support::FreshTempDir("recording-report", name);
}

// --- SeriesDecimator ---

TEST(SeriesDecimator, AMillionRowsKeepAtMostSixPointsPerBucketAndEveryExtreme) {
  constexpr std::uint64_t kRows = 1'000'000;
  constexpr std::size_t kBuckets = 500;
  SeriesDecimator d(kRows, kBuckets);
  for (std::uint64_t i = 0; i < kRows; ++i) {
    const double x = static_cast<double>(i);
    double y = std::sin(0.001 * x) + 0.01 * std::sin(3.7 * x);
    if (i == 654'321) y = 10.0;  // a one-row spike
    if (i == 123) y = -10.0;     // and a dip
    d.Add(x, y);
  }
  const std::vector<PlotPoint> points = d.Finish();
  EXPECT_LE(points.size(), SeriesDecimator::kMaxPointsPerBucket * kBuckets);
  EXPECT_GE(points.size(), 2 * kBuckets);  // first and last of each bucket
  auto has = [&](double x, double y) {
    return std::any_of(points.begin(), points.end(),
                       [&](const PlotPoint& p) { return p.x == x && p.y == y; });
  };
  EXPECT_TRUE(has(654'321.0, 10.0));
  EXPECT_TRUE(has(123.0, -10.0));
  EXPECT_EQ(points.front().x, 0.0);
  EXPECT_EQ(points.back().x, static_cast<double>(kRows - 1));
  EXPECT_TRUE(std::is_sorted(points.begin(), points.end(),
                             [](const PlotPoint& a, const PlotPoint& b) { return a.x < b.x; }));
}

TEST(SeriesDecimator, NoMoreRowsThanBucketsKeepsEveryPoint) {
  SeriesDecimator d(100, 500);
  for (int i = 0; i < 100; ++i) d.Add(i, i % 2 == 0 ? 1.0 : -1.0);
  const std::vector<PlotPoint> points = d.Finish();
  ASSERT_EQ(points.size(), 100u);
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(points[static_cast<std::size_t>(i)].x, i);
    EXPECT_EQ(points[static_cast<std::size_t>(i)].y, i % 2 == 0 ? 1.0 : -1.0);
  }
}

TEST(SeriesDecimator, BucketsWithoutAPointBreakTheLineOnce) {
  SeriesDecimator d(1000, 10);
  for (int i = 0; i < 1000; ++i) d.Add(i, i >= 300 && i < 600 ? kNaN : 1.0 * i);
  const std::vector<PlotPoint> points = d.Finish();
  const auto gaps = std::count_if(points.begin(), points.end(),
                                  [](const PlotPoint& p) { return std::isnan(p.x); });
  EXPECT_EQ(gaps, 1);
  EXPECT_FALSE(std::isnan(points.back().x));
}

// --- the report ---

// A recording of `rows` cycles at 1 kHz: a right arm of two joints whose first joint has a
// one-row spike (+5 rad) and dip (−4 rad) amid a slow sine, two markers of which only marker
// 0 has a target throughout and marker 1 only in the first half of the rows (NaN after: the
// task stopped controlling it).
struct Recording {
  fs::path dir;
  std::uint64_t rows;
  std::uint64_t spike_row, dip_row;
  std::vector<std::string> columns;
};

Recording WriteRecording(const fs::path& dir, std::uint64_t rows) {
  Recording r{dir, rows, rows * 2 / 3, rows / 5, {}};
  std::vector<std::string>& c = r.columns;
  c = {"cycle", "t_s", "state", "fault"};
  for (const char* what : {"q", "qd", "qref"}) {
    for (int j = 0; j < 2; ++j) c.push_back(fmt::format("right_arm_{}{}", what, j));
  }
  for (const char* suffix : {"", "_target", "_error"}) {
    for (int m = 0; m < 2; ++m) {
      for (const char* f : {"l_u", "l_v", "r_u", "r_v"}) {
        c.push_back(fmt::format("m{}_{}{}", m, f, suffix));
      }
    }
  }
  for (const char* name : {"wake_latency_us", "compute_us", "overrun", "missed_periods"}) {
    c.push_back(name);
  }
  fs::create_directories(dir / "data");
  std::string text = "#";
  for (std::size_t i = 0; i < c.size(); ++i) text += (i ? "\t" : " ") + c[i];
  text += '\n';
  for (std::uint64_t k = 0; k < rows; ++k) {
    const double t = 0.001 * static_cast<double>(k);
    std::vector<double> v{static_cast<double>(k), t, 3, 0};
    double q0 = 0.3 * std::sin(t);
    if (k == r.spike_row) q0 = 5.0;
    if (k == r.dip_row) q0 = -4.0;
    v.insert(v.end(), {q0, 0.1, 0.3 * std::cos(t), 0.0, kNaN, kNaN});
    std::vector<double> features, targets, errors;
    for (int m = 0; m < 2; ++m) {
      for (int f = 0; f < 4; ++f) {
        const double feature = 100.0 + 50.0 * m + 10.0 * f + 20.0 * std::sin(t + f);
        const bool target = m == 0 || k < rows / 2;
        features.push_back(feature);
        targets.push_back(target ? 120.0 + 50.0 * m + 10.0 * f : kNaN);
        errors.push_back(target ? targets.back() - feature : kNaN);
      }
    }
    v.insert(v.end(), features.begin(), features.end());
    v.insert(v.end(), targets.begin(), targets.end());
    v.insert(v.end(), errors.begin(), errors.end());
    v.insert(v.end(), {20.0 + static_cast<double>(k % 7), 100.0, k == 77 ? 1.0 : 0.0, 0.0});
    for (std::size_t i = 0; i < v.size(); ++i) {
      text += (i ? "\t" : "") + (std::isnan(v[i]) ? std::string("NaN") : fmt::format("{}", v[i]));
    }
    text += '\n';
  }
  std::ofstream(dir / "data" / "cycles.tsv") << text;
  json columns = json::array();
  for (const std::string& name : c) columns.push_back({{"name", name}, {"unit", "?"}});
  const json meta = {
      {"kind", "cubreachd recording"},
      {"format", 1},
      {"data", "data/cycles.tsv"},
      {"complete", true},
      {"start_utc", "2026-12-24T00:00:00Z"},
      {"stop_utc", "2026-12-24T00:01:05Z"},
      {"backend", "sim"},
      {"config_file", "/etc/cubreach/test.yaml"},
      {"period_s", 0.001},
      {"every_n_cycles", 1},
      {"groups",
       {{{"name", "right_arm"},
         {"joints", 2},
         {"recorded_joints", 2},
         {"joint_names", {"r_shoulder_pitch", "r_shoulder_roll"}}}}},
      {"state_names", {"INIT", "IDLE", "HOLD", "BABBLING", "TRACKING", "REACHING", "FAULT"}},
      {"fault_causes", {"none"}},
      {"columns", columns},
      {"records_written", rows},
      {"records_dropped", 0}};
  std::ofstream(dir / "recording.json") << meta.dump(2);
  return r;
}

// The blocks (`index i`) of a plot's data file: each a list of points (NaN, NaN: a gap).
std::vector<std::vector<PlotPoint>> ReadBlocks(const fs::path& dat) {
  std::vector<std::vector<PlotPoint>> blocks(1);
  std::istringstream in(ReadText(dat));
  int blank = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) {
      if (++blank == 2) blocks.emplace_back();
      continue;
    }
    if (blank == 1) blocks.back().push_back({kNaN, kNaN});
    blank = 0;
    std::istringstream fields(line);
    std::string x, y;
    fields >> x >> y;
    blocks.back().push_back({std::stod(x), std::stod(y)});
  }
  return blocks;
}

// The vertices an SVG draws (gnuplot's paths: "M x,y L x,y …").
std::size_t SvgVertices(const fs::path& svg) {
  const std::string text = ReadText(svg);
  static const std::regex vertex("[ML]-?[0-9.]+,-?[0-9.]+");
  return static_cast<std::size_t>(
      std::distance(std::sregex_iterator(text.begin(), text.end(), vertex), {}));
}

// The joints plot is 1100 px wide: its series are decimated into 1100 buckets.
constexpr std::size_t kJointsBuckets = 1100;

TEST(RecordingReport, PlotsHoldABoundedNumberOfPointsWhateverTheLengthAndKeepTheExtremes) {
  const fs::path base = TempDir("decimated");
  const Recording r = WriteRecording(base / "long", 60'000);
  const ReportFiles files = WriteRecordingReport(r.dir);
  EXPECT_TRUE(files.warnings.empty()) << files.warnings.front();
  // The SVG draws no more than the decimated points (and its frame, grid and key); every row
  // plotted would be 4 × 60,000.
  const std::size_t bound = 4 * SeriesDecimator::kMaxPointsPerBucket * kJointsBuckets + 2000;
  EXPECT_LE(SvgVertices(r.dir / "plots" / "joints-right_arm.svg"), bound);
  // Series: q0, q1 (the set-points are NaN: none), qd0, qd1.
  const auto blocks = ReadBlocks(r.dir / "plots" / "joints-right_arm.dat");
  ASSERT_EQ(blocks.size(), 4u);
  for (const auto& block : blocks) {
    EXPECT_LE(block.size(), SeriesDecimator::kMaxPointsPerBucket * kJointsBuckets);
  }
  const auto [least, greatest] =
      std::minmax_element(blocks[0].begin(), blocks[0].end(),
                          [](const PlotPoint& a, const PlotPoint& b) { return a.y < b.y; });
  EXPECT_EQ(greatest->y, 5.0);
  EXPECT_NEAR(greatest->x, 0.001 * static_cast<double>(r.spike_row), 1e-9);
  EXPECT_EQ(least->y, -4.0);
  EXPECT_NEAR(least->x, 0.001 * static_cast<double>(r.dip_row), 1e-9);
  EXPECT_NEAR(blocks[0].back().x, 0.001 * static_cast<double>(r.rows - 1), 1e-9);
  // The loop's one overrun is there.
  const auto timing = ReadBlocks(r.dir / "plots" / "loop-timing.dat");
  ASSERT_EQ(timing.size(), 3u);
  ASSERT_EQ(timing[2].size(), 1u);
  EXPECT_NEAR(timing[2][0].x, 0.077, 1e-9);
  EXPECT_EQ(timing[2][0].y, 20.0 + 77 % 7 + 100.0);
}

// The RMS is over the errors a row has: marker 1's stop half way, and the RMS goes on over
// marker 0's alone (an RMS over all would have no value there, or, with 0.0 for the missing
// targets, the estimates themselves).
TEST(RecordingReport, TheErrorsRmsIsOverTheFeaturesThatHaveATargetInTheRow) {
  // Fewer rows than the plot's 900 pixels: every row is plotted.
  const Recording r = WriteRecording(TempDir("rms") / "rec", 800);
  WriteRecordingReport(r.dir);
  const auto blocks = ReadBlocks(r.dir / "plots" / "errors.dat");
  ASSERT_EQ(blocks.size(), 1u + 8u);  // the RMS, each error
  const std::vector<PlotPoint>& rms = blocks[0];
  ASSERT_EQ(rms.size(), r.rows);
  for (std::uint64_t k : {std::uint64_t{10}, r.rows / 2 + 10, r.rows - 1}) {
    const double t = 0.001 * static_cast<double>(k);
    double sum = 0.0;
    int n = 0;
    for (int m = 0; m < 2; ++m) {
      if (m == 1 && k >= r.rows / 2) continue;
      for (int f = 0; f < 4; ++f) {
        const double e = 20.0 - 20.0 * std::sin(t + f);
        sum += e * e;
        ++n;
      }
    }
    EXPECT_NEAR(rms[k].x, t, 1e-9);
    EXPECT_NEAR(rms[k].y, std::sqrt(sum / n), 1e-4) << "row " << k;
  }
}

// A table cut in the middle of a row (as a copy cut short, or a disk that filled): the report
// is made of the rows that are there, and says, at its top and in the warnings (which
// `cubreach report` prints on stderr), that the table is truncated, where, and how many rows
// recording.json says are missing. It exits 0: a report of what is there is still useful.
TEST(RecordingReport, ATruncatedTableIsReportedWithItsLineAndThePlotsShowTheRowsThatAreThere) {
  const Recording r = WriteRecording(TempDir("truncated") / "rec", 3000);
  const fs::path table = r.dir / "data" / "cycles.tsv";
  const std::string text = ReadText(table);
  std::size_t cut = text.size() / 2;
  while (text[cut] == '\n' || text[cut - 1] == '\n') ++cut;  // in the middle of a row
  fs::resize_file(table, cut);
  const std::uint64_t complete = static_cast<std::uint64_t>(
      std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(cut), '\n') - 1);
  const std::uint64_t cut_line = complete + 2;  // the header is line 1

  std::string out, err;
  const int code = test_support::Run({CUBREACH_EXE, "report", r.dir.string()},
                                     r.dir.parent_path() / "report", &out, &err);
  ASSERT_EQ(code, 0) << out << err;
  const std::string line = fmt::format("line {}", cut_line);
  EXPECT_NE(err.find("truncated"), std::string::npos) << err;
  EXPECT_NE(err.find(line), std::string::npos) << err;
  EXPECT_NE(err.find(fmt::format("recording.json says 3000 rows were written, data/cycles.tsv "
                                 "holds {}: {} rows are missing",
                                 complete, 3000 - complete)),
            std::string::npos)
      << err;
  EXPECT_NE(err.find("checking data/cycles.tsv"), std::string::npos) << err;  // progress
  const std::string md = ReadText(r.dir / "report.md");
  const std::size_t warning = md.find("**Warning:** data/cycles.tsv is truncated");
  ASSERT_NE(warning, std::string::npos) << md;
  EXPECT_LT(warning, md.find("## Joints")) << md;
  EXPECT_NE(md.find(line), std::string::npos) << md;
  EXPECT_NE(md.find(fmt::format("{} rows in the table", complete)), std::string::npos) << md;
  EXPECT_EQ(md.find("3000 rows in the table"), std::string::npos) << md;
  test_support::ExpectPlot(r.dir / "plots" / "joints-right_arm");
  const auto blocks = ReadBlocks(r.dir / "plots" / "joints-right_arm.dat");
  EXPECT_NEAR(blocks[0].back().x, 0.001 * static_cast<double>(complete - 1), 1e-9);
}

TEST(RecordingReport, AMalformedRowIsLeftOutAndNamedByItsLine) {
  const Recording r = WriteRecording(TempDir("malformed") / "rec", 500);
  const fs::path table = r.dir / "data" / "cycles.tsv";
  std::istringstream in(ReadText(table));
  std::string text;
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (number == 10) line = line.substr(0, line.find('\t', 20));  // fewer fields
    if (number == 20) line.replace(line.find('\t') + 1, 5, "x\"y<z");
    text += line + '\n';
  }
  std::ofstream(table) << text;
  const ReportFiles files = WriteRecordingReport(r.dir);
  ASSERT_FALSE(files.warnings.empty());
  const std::string& w = files.warnings.front();
  EXPECT_NE(w.find("data/cycles.tsv has 2 malformed rows (left out)"), std::string::npos) << w;
  EXPECT_NE(w.find(fmt::format("line 10: ")), std::string::npos) << w;
  EXPECT_NE(w.find(fmt::format(" fields, not {}", r.columns.size())), std::string::npos) << w;
  EXPECT_NE(w.find("line 20: field 2 ('x\"y<z"), std::string::npos) << w;
  EXPECT_NE(ReadText(r.dir / "report.md").find("498 rows in the table"), std::string::npos);
}

// A recording whose table is gone is reported from its MCAP file (the daemon's writer,
// daemon::McapRecordingSink, fed the table's rows): the same rows, so the same plotted data.
TEST(RecordingReport, WithoutItsTableARecordingIsReportedFromItsMcapFileAlike) {
  const fs::path base = TempDir("mcap");
  const Recording r = WriteRecording(base / "rec", 3000);
  (void)WriteRecordingReport(r.dir);
  const test_support::Tsv table = test_support::ReadTsv(r.dir / "data" / "cycles.tsv");
  {
    daemon::McapRecordingLayout layout;
    layout.columns = table.columns;
    layout.units.assign(table.columns.size(), "?");
    layout.time_column = table.col("t_s");
    for (int j = 0; j < 2; ++j) {
      layout.joint_names.push_back(fmt::format("j{}", j));
      layout.position_columns.push_back(table.col(fmt::format("right_arm_q{}", j)));
      layout.velocity_columns.push_back(table.col(fmt::format("right_arm_qd{}", j)));
    }
    const std::atomic<std::int64_t> t0_ns{1'000'000'000};
    daemon::McapRecordingSink sink(r.dir / "data" / "recording.mcap", layout, &t0_ns);
    for (const std::vector<double>& row : table.rows) sink.Append(row);
    sink.Finish();
  }
  const fs::path from_table = base / "from-table";
  fs::rename(r.dir / "plots", from_table);
  fs::remove(r.dir / "data" / "cycles.tsv");

  const ReportFiles files = WriteRecordingReport(r.dir);
  EXPECT_TRUE(files.warnings.empty()) << files.warnings.front();
  EXPECT_NE(ReadText(r.dir / "report.md").find("3000 rows in the table"), std::string::npos);
  int compared = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(from_table)) {
    if (e.path().extension() != ".dat") continue;
    EXPECT_EQ(ReadText(r.dir / "plots" / e.path().filename()), ReadText(e.path()))
        << e.path().filename();
    ++compared;
  }
  EXPECT_GE(compared, 4);
}

}  // namespace
}  // namespace cubreach::report
