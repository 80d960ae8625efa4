// `cubreach report RUN_DIR` as a real process, on a run folder whose data files are written
// here with the demo's own writers: the plots are remade (real PNG and SVG files) with
// report.md; a missing folder, a folder that is no run, and a failing gnuplot are clear errors
// with a nonzero exit status. (The report of a cubreachd recording: recording_report_test.cc
// and tests/daemon.)

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "apps/common/report.h"
#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test_support::ExpectPlot;
using test_support::ReadText;

fs::path TempDir(const std::string& name) {
  return test_support::FreshTempDir("report", name);
}

// A reach whose features close in on their targets, and the model's tables.
void WriteDemoRun(const fs::path& run) {
  WriteSummary(run, {{"scenario", {{"name", "test"}}},
                     {"model", {{"kind", "anfis"}}},
                     {"result", {{"reaches", 1}, {"succeeded", 1}}},
                     {"cameras", {{"width", 320}, {"height", 240}}},
                     {"reaches", {{{"index", 1}, {"success", true}, {"servo", "converged"}}}}});
  std::vector<control::TelemetryRecord> records(200);
  for (std::size_t k = 0; k < records.size(); ++k) {
    control::TelemetryRecord& r = records[k];
    r.time_ns = static_cast<std::int64_t>(k) * 10'000'000;
    r.phase = control::Phase::kServoing;
    r.servo =
        k + 1 < records.size() ? control::ServoStatus::kRunning : control::ServoStatus::kConverged;
    const double a = std::exp(-static_cast<double>(k) / 40.0);
    for (std::size_t i = 0; i < r.target.size(); ++i) {
      r.target[i] = 60.0 + 8.0 * static_cast<double>(i);
      r.estimate[i] = r.target[i] + 30.0 * a;
      r.measured[i] = r.estimate[i];
      r.weights[i] = 1.0;
    }
    r.error_px = 30.0 * a;
    r.rms_px = 20.0 * a;
  }
  WriteReachTelemetry(run, 1, records);
  WriteTable(run / "data" / "model_accuracy.tsv",
             {"output", "rules", "train_rmse_px", "check_rmse_px", "check_max_px"},
             {{0, 12, 0.5, 0.7, 2.0},
              {1, 12, 0.4, 0.6, 1.8},
              {2, 10, 0.6, 0.9, 2.5},
              {3, 10, 0.5, 0.8, 2.1}});
  std::vector<std::vector<double>> curves;
  for (int e = 1; e <= 30; ++e) {
    std::vector<double> row{static_cast<double>(e)};
    for (int o = 0; o < 8; ++o) row.push_back(5.0 / e + 0.1 * o);
    curves.push_back(row);
  }
  WriteTable(run / "data" / "training_curves.tsv",
             {"epoch", "uL", "uL_check", "vL", "vL_check", "uR", "uR_check", "vR", "vR_check"},
             curves);
}

int Report(const fs::path& run, const fs::path& base, std::string* out, std::string* err,
           const std::map<std::string, std::string>& env = {}) {
  return test_support::Run({CUBREACH_EXE, "report", run.string()}, base, out, err, env);
}

TEST(ReportVerb, RemakesTheDemoPlotsAndReportFromTheData) {
  const fs::path dir = TempDir("demo");
  const fs::path run = dir / "run";
  WriteDemoRun(run);
  ASSERT_FALSE(fs::exists(run / "plots"));
  std::string out, err;
  ASSERT_EQ(Report(run, dir / "report", &out, &err), 0) << out << err;
  for (const char* plot :
       {"reach-01-paths", "reach-01-error", "model-accuracy", "training-curves", "table-map"}) {
    ExpectPlot(run / "plots" / plot);
  }
  const std::string md = ReadText(run / "report.md");
  EXPECT_NE(md.find("# cubreach demo"), std::string::npos) << md;
  EXPECT_NE(md.find("![paths](plots/reach-01-paths.png)"), std::string::npos) << md;
  EXPECT_NE(md.find("![table map](plots/table-map.png)"), std::string::npos) << md;
  EXPECT_NE(out.find("demo run: 10 plots"), std::string::npos) << out;
  // What was not there is said, not fatal.
  EXPECT_NE(err.find("babble.dat is missing"), std::string::npos) << err;
}

// Both arms' tiles and a ball refused before the arm moved (its errors null): the tiles table
// says each tile's arm, the table map's data labels each ball with its arm and its tile among
// that arm's, and the refused ball does not stop the report.
TEST(ReportVerb, TilesOfBothArmsAndARefusedBallAreReported) {
  const fs::path dir = TempDir("arms");
  const fs::path run = dir / "run";
  WriteDemoRun(run);
  const json ball = json::array({0.25, -0.1, 0.59});
  WriteSummary(run, {{"scenario", {{"name", "test"}}},
                     {"model", {{"kind", "anfis"}}},
                     {"result", {{"reaches", 3}, {"succeeded", 2}}},
                     {"cameras", {{"width", 320}, {"height", 240}}},
                     {"table", {{"top_centre", {0.45, 0.0, 0.55}}, {"top_size", {0.6, 1.0}}}},
                     {"tiles",
                      {{{"name", "base"}, {"arm", "right"}},
                       {{"name", "tile-1"}, {"arm", "right"}},
                       {{"name", "left-base"}, {"arm", "left"}},
                       {{"name", "left-tile-1"}, {"arm", "left"}}}},
                     {"reaches",
                      {{{"index", 1},
                        {"success", true},
                        {"tile", "tile-1"},
                        {"true_image_error_px", 0.4},
                        {"hand_target_distance_mm", 1.5},
                        {"p_world_ball", ball}},
                       {{"index", 2},
                        {"success", false},
                        {"refused", "unreachable"},
                        {"true_image_error_px", nullptr},
                        {"hand_target_distance_mm", nullptr},
                        {"p_world_ball", {0.4, 0.0, 0.59}}},
                       {{"index", 3},
                        {"success", true},
                        {"tile", "left-tile-1"},
                        {"p_world_ball", {0.25, 0.1, 0.59}}}}}});
  std::string out, err;
  ASSERT_EQ(Report(run, dir / "report", &out, &err), 0) << out << err;
  const std::string md = ReadText(run / "report.md");
  EXPECT_NE(md.find("| left-tile-1 | left |"), std::string::npos) << md;
  EXPECT_NE(md.find("| tile-1 | right |"), std::string::npos) << md;
  // index x y result tile left_arm: ball 1 the right arm's tile 1, ball 3 the left arm's tile 1.
  std::istringstream map(ReadText(run / "data" / "table-map.tsv"));
  std::map<int, std::pair<double, double>> labels;
  for (std::string line; std::getline(map, line);) {
    if (line.empty() || line[0] == '#' || line[0] == 'i') continue;
    std::istringstream row(line);
    double index = 0, x = 0, y = 0, result = 0, tile = 0, left = 0;
    if (row >> index >> x >> y >> result >> tile >> left)
      labels[static_cast<int>(index)] = {tile, left};
  }
  ASSERT_EQ(labels.size(), 3u) << ReadText(run / "data" / "table-map.tsv");
  EXPECT_EQ(labels[1], (std::pair<double, double>{1.0, 0.0}));
  EXPECT_EQ(labels[2].first, -1.0);
  EXPECT_EQ(labels[3], (std::pair<double, double>{1.0, 1.0}));
  ExpectPlot(run / "plots" / "reaches");
}

TEST(ReportVerb, AMissingFolderIsAClearErrorWithANonzeroExit) {
  const fs::path dir = TempDir("missing");
  std::string out, err;
  EXPECT_EQ(Report(dir / "no-such-run", dir / "report", &out, &err), 2);
  EXPECT_NE(err.find("cubreach: report: '" + (dir / "no-such-run").string() + "' is not a folder"),
            std::string::npos)
      << err;
}

TEST(ReportVerb, AFolderWithoutSummarySaysWhatIsMissing) {
  const fs::path dir = TempDir("nosummary");
  fs::create_directories(dir / "run" / "data");
  std::string out, err;
  EXPECT_EQ(Report(dir / "run", dir / "report", &out, &err), 2);
  EXPECT_NE(err.find("has no summary.json"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "run" / "report.md"));
}

TEST(ReportVerb, AFailingGnuplotIsReportedWithItsMessage) {
  const fs::path dir = TempDir("gnuplot");
  WriteDemoRun(dir / "run");
  // A gnuplot that fails, first on PATH.
  fs::create_directories(dir / "bin");
  std::ofstream(dir / "bin" / "gnuplot")
      << "#!/bin/sh\necho 'line 3: unknown terminal' >&2\nexit 1\n";
  fs::permissions(dir / "bin" / "gnuplot", fs::perms::owner_all);
  std::string out, err;
  const std::string path = (dir / "bin").string() + ":" + std::getenv("PATH");
  EXPECT_EQ(Report(dir / "run", dir / "report", &out, &err, {{"PATH", path}}), 1);
  EXPECT_NE(err.find("cubreach: report: gnuplot failed on"), std::string::npos) << err;
  EXPECT_NE(err.find("unknown terminal"), std::string::npos) << err;
}

}  // namespace
}  // namespace cubreach::report
