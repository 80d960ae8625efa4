// `cubreach report RUN_DIR`: remakes the plots and report.md of a run folder from its data — a
// `cubreach demo` run (summary.json, data/*.tsv) or a cubreachd recording (recording.json,
// data/cycles.tsv).

#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "apps/common/report.h"
#include "apps/cubreach/verbs.h"

namespace cubreach::cli {

namespace fs = std::filesystem;

void AddReportVerb(CLI::App* app) {
  auto run_dir = std::make_shared<std::string>();
  CLI::App* verb = app->add_subcommand(
      "report",
      "Remake the plots and report.md of a run folder: a demo run or a cubreachd recording");
  verb->add_option("RUN_DIR", *run_dir, "The run folder")->required();
  verb->callback([run_dir] {
    const fs::path dir = *run_dir;
    if (!fs::is_directory(dir)) {
      throw ExitError{2, fmt::format("report: '{}' is not a folder", dir.string())};
    }
    const bool recording = report::IsRecording(dir);
    if (!recording && !fs::exists(dir / "summary.json")) {
      throw ExitError{2, fmt::format("report: '{}' has no summary.json (of a demo run) nor "
                                     "recording.json (of a cubreachd recording)",
                                     dir.string())};
    }
    report::ReportFiles files;
    try {
      // A long recording takes a while: say how far it is.
      files = recording ? report::WriteRecordingReport(dir,
                                                       [](const std::string& line) {
                                                         fmt::print(stderr,
                                                                    "cubreach: report: {}\n", line);
                                                       })
                        : report::WriteReport(dir);
    } catch (const std::exception& e) {  // gnuplot, unreadable or malformed data
      throw ExitError{1, fmt::format("report: {}", e.what())};
    }
    for (const std::string& w : files.warnings) fmt::print(stderr, "cubreach: report: {}\n", w);
    fmt::print("{}: {} plots, {}\n", recording ? "recording" : "demo run", files.plots.size(),
               files.markdown.string());
  });
}

}  // namespace cubreach::cli
