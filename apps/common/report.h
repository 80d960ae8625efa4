#pragma once

/// @file
/// The run report: a folder that a reach session fills with data files, from which plots
/// (gnuplot, PNG and SVG) and a markdown summary are made. Writing data and making the report
/// are separate, so that `cubreach report RUN_DIR` can remake a report from the data alone.
///
/// Layout of RUN_DIR:
/// @code
///   summary.json              what the run did (written by the session; read here)
///   colors.yaml               the colour database learnt          (optional)
///   babble.dat                the babbling dataset                (optional)
///   model.json                the trained forward model           (optional)
///   data/model_accuracy.tsv   per output: rules, train and held-out RMSE, held-out max
///   data/training_curves.tsv  per epoch: train and held-out RMSE of each output
///   data/reach-NN.tsv         per cycle of reach NN: error and every feature (estimate,
///                             target, measured) — see ReachTelemetryColumns()
///   data/reach-NN-truth.tsv   per frame of reach NN: true palm image points, ball, palm
///   pictures/*.png            start and end pictures (world view, both eyes)
///   plots/*.gp, *.png, *.svg  made by WriteReport
///   report.md                 made by WriteReport
/// @endcode
/// Every file is written atomically. A cubreachd recording (recording.json, data/cycles.tsv)
/// gets its own report: WriteRecordingReport (its plots' data in plots/*.dat).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "control/controller.h"

namespace cubreach::report {

/// The column names of data/reach-NN.tsv, in order.
std::vector<std::string> ReachTelemetryColumns();

/// Writes data/reach-NN.tsv from a reach's telemetry (records from `start_ns` on; time in the
/// file is relative to it). Returns the path.
std::filesystem::path WriteReachTelemetry(const std::filesystem::path& run_dir, int index,
                                          const std::vector<control::TelemetryRecord>& records);

/// A tab-separated table with a "# " header line of column names.
void WriteTable(const std::filesystem::path& path, const std::vector<std::string>& columns,
                const std::vector<std::vector<double>>& rows);

/// Writes an image as PNG, atomically.
void WritePng(const std::filesystem::path& path, const cv::Mat& image);

/// Writes `summary` as RUN_DIR/summary.json (atomically, pretty-printed).
void WriteSummary(const std::filesystem::path& run_dir, const nlohmann::json& summary);
nlohmann::json ReadSummary(const std::filesystem::path& run_dir);

/// What WriteReport made.
struct ReportFiles {
  std::vector<std::filesystem::path> plots;  ///< PNG and SVG files
  std::filesystem::path markdown;
  std::vector<std::string> warnings;  ///< e.g. a data file that is missing (its plot is skipped)
};

/// Makes the plots and report.md from the data in `run_dir`. Runs `gnuplot` (it must be on
/// PATH: std::runtime_error otherwise, or when a script fails, with gnuplot's message).
ReportFiles WriteReport(const std::filesystem::path& run_dir);

/// Runs the gnuplot script `script` (in its folder) for `out_base`.png and `out_base`.svg
/// ("W,H" sizes), each written under a temporary name and renamed; adds them to `files`.
/// Throws std::runtime_error with gnuplot's message when it fails or is not installed.
void RunGnuplot(const std::filesystem::path& script, const std::filesystem::path& out_base,
                const std::string& png_size, const std::string& svg_size, ReportFiles* files);

/// A cubreachd recording folder (it has recording.json; apps/cubreachd/recording.h).
bool IsRecording(const std::filesystem::path& run_dir);

/// Called with a line of progress (what is being read or plotted, how far).
using RecordingReportProgress = std::function<void(const std::string&)>;

/// Makes the plots and report.md of a cubreachd recording: every joint group's positions,
/// set-points and velocities against time, the loop's timing, the supervisor state, and the
/// features against their targets and the error when those columns hold data. Reads
/// data/cycles.tsv (or, from a recording that was not finished, data/cycles.tsv.partial, with
/// a warning; or, without either, data/recording.mcap's /cubreach/telemetry rows), twice: to check
/// it, then into each plot's series, decimated for the plot's width (SeriesDecimator,
/// apps/common/decimate.h) and written to plots/TAG.dat. A table that is truncated (a last line
/// without its newline), has malformed rows (left out, named by line) or fewer rows than
/// recording.json says were written still gets its report, with warnings (in `warnings` and at the
/// top of report.md). Throws std::runtime_error as WriteReport does, or for a recording without
/// recording.json, a header or a required column.
ReportFiles WriteRecordingReport(const std::filesystem::path& run_dir,
                                 const RecordingReportProgress& progress = {});

/// The markdown summary alone (also part of report.md), from summary.json's content.
std::string SummaryMarkdown(const nlohmann::json& summary);

}  // namespace cubreach::report
