// The report of a cubreachd recording (recording.json + data/cycles.tsv): the same folder
// layout as a demo run's report (plots/*.gp, *.png, *.svg; report.md).

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "apps/common/decimate.h"
#include "apps/common/recording_files.h"
#include "apps/common/report.h"
#include "core/atomic_file.h"
#include "core/config_schema.h"
#include "ros2/cdr.h"
#include "ros2/mcap_reader.h"
#include "ros2/messages.h"

namespace cubreach::report {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kMetaFile = app::kRecordingMetaFile;

std::string GpQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    q += c;
    if (c == '\'') q += '\'';
  }
  return q + "'";
}

const char* kColours[] = {"#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
                          "#a6761d", "#666666", "#1f78b4", "#b2df8a", "#fb9a99", "#cab2d6"};
const char* Colour(std::size_t i) {
  return kColours[i % (sizeof(kColours) / sizeof(*kColours))];
}

// The table's column names (its "# " header line: tab-separated; a recording older than that
// has them space-separated).
std::vector<std::string> ReadHeader(const fs::path& table) {
  std::ifstream in(table);
  std::string line;
  if (!in || !std::getline(in, line) || line.rfind("#", 0) != 0) {
    throw std::runtime_error(
        fmt::format("{}: no \"# \" header line of column names", table.string()));
  }
  std::istringstream words(line.substr(1));
  std::vector<std::string> columns;
  for (std::string w; words >> w;) columns.push_back(w);
  return columns;
}

using Row = std::vector<double>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The `n` tab-separated numbers of `line` ("NaN" for none) into `values`; false, saying what is
// wrong in `what`, for another number of fields or a field that is no number.
bool ParseRow(std::string_view line, std::size_t n, Row* values, std::string* what) {
  std::size_t field = 0, begin = 0;
  while (true) {
    std::size_t end = line.find('\t', begin);
    if (end == std::string_view::npos) end = line.size();
    if (field < n) {
      const std::string_view text = line.substr(begin, end - begin);
      double v = kNaN;
      if (text != "NaN") {
        const auto [stop, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
        if (ec == std::errc::result_out_of_range) {
          v = std::strtod(std::string(text).c_str(), nullptr);  // subnormal or huge: strtod's
        } else if (text.empty() || ec != std::errc() || stop != text.data() + text.size()) {
          *what =
              fmt::format("field {} ('{}') is not a number", field + 1, config::Excerpt(text, 24));
          return false;
        }
      }
      (*values)[field] = v;
    }
    ++field;
    if (end == line.size()) break;
    begin = end + 1;
  }
  if (field != n) {
    *what = fmt::format("{} fields, not {}", field, n);
    return false;
  }
  return true;
}

// What reading the table found besides its rows.
struct TableCheck {
  std::uint64_t rows{0};         // well-formed rows
  std::vector<bool> has_data;    // per column: a value other than NaN in some row
  std::uint64_t bad_rows{0};     // malformed rows (left out)
  std::vector<std::string> bad;  // the first few of them: "line N: what"
  std::uint64_t cut_line{0};     // the last line when it has no newline (left out); 0: none
};
constexpr std::size_t kBadRowsNamed = 5;

// Calls `on_row` with each well-formed row of `table` after its header, in order, at most
// `max_rows` of them; says in `check` what else it found. A last line without its newline is
// a row cut short (a file cut, or a writer that stopped mid-row): left out, even when it parses.
template <typename OnRow>
void ReadRows(const fs::path& table, std::size_t num_columns, std::uint64_t max_rows,
              const std::string& what, const RecordingReportProgress& progress, TableCheck* check,
              OnRow&& on_row) {
  std::ifstream in(table, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("cannot read '{}'", table.string()));
  const auto size = std::max<std::uintmax_t>(fs::file_size(table), 1);
  check->has_data.assign(num_columns, false);
  Row row(num_columns, kNaN);
  std::string line, why;
  std::uintmax_t read = 0;
  int said = 0;            // tenths said
  std::getline(in, line);  // the header
  read += line.size() + 1;
  for (std::uint64_t number = 2; check->rows < max_rows && std::getline(in, line); ++number) {
    read += line.size() + 1;
    if (progress && static_cast<int>(10 * read / size) > said) {
      said = static_cast<int>(10 * read / size);
      progress(fmt::format("{}: {}%", what, std::min(100, 10 * said)));
    }
    if (in.eof()) {  // no newline after it
      if (!line.empty()) check->cut_line = number;
      break;
    }
    if (line.empty() || line[0] == '#') continue;
    if (!ParseRow(line, num_columns, &row, &why)) {
      if (check->bad.size() < kBadRowsNamed) {
        check->bad.push_back(fmt::format("line {}: {}", number, why));
      }
      ++check->bad_rows;
      continue;
    }
    for (std::size_t c = 0; c < num_columns; ++c) {
      if (!std::isnan(row[c])) check->has_data[c] = true;
    }
    ++check->rows;
    on_row(row);
  }
}

// The MCAP file's telemetry channel (apps/cubreachd/mcap_recording.h); McapError when the file
// has none.
const ros2::McapChannel& TelemetryChannel(const ros2::McapReader& reader) {
  for (const auto& [id, channel] : reader.channels()) {
    if (channel.topic == app::kTelemetryRecordingTopic) return channel;
  }
  throw ros2::McapError(
      fmt::format("{}: no channel {}", reader.path().string(), app::kTelemetryRecordingTopic));
}

std::vector<std::string> McapColumns(const ros2::McapReader& reader) {
  const ros2::McapChannel& channel = TelemetryChannel(reader);
  const auto it = channel.metadata.find("columns");
  if (it == channel.metadata.end() || it->second.empty()) {
    throw ros2::McapError(
        fmt::format("{}: channel {} names no columns", reader.path().string(), channel.topic));
  }
  std::vector<std::string> columns;
  std::istringstream names(it->second);
  for (std::string name; std::getline(names, name, '\t');) columns.push_back(name);
  return columns;
}

// ReadRows for data/recording.mcap: each /cubreach/telemetry message is a row; one that does
// not decode, or holds another number of values, is left out and named by its sequence.
template <typename OnRow>
void ReadMcapRows(const ros2::McapReader& reader, std::size_t num_columns, std::uint64_t max_rows,
                  TableCheck* check, OnRow&& on_row) {
  const std::uint16_t channel = TelemetryChannel(reader).id;
  check->has_data.assign(num_columns, false);
  ros2::Float64MultiArray message;
  reader.ReadMessages([&](const ros2::McapMessage& m) {
    if (m.channel->id != channel || check->rows >= max_rows) return;
    std::string why;
    try {
      message = ros2::Decode<ros2::Float64MultiArray>(m.data);
      if (message.data.size() != num_columns) {
        why = fmt::format("{} values, not {}", message.data.size(), num_columns);
      }
    } catch (const ros2::CdrError& e) {
      why = e.what();
    }
    if (!why.empty()) {
      if (check->bad.size() < kBadRowsNamed) {
        check->bad.push_back(fmt::format("message {}: {}", m.sequence, why));
      }
      ++check->bad_rows;
      return;
    }
    for (std::size_t c = 0; c < num_columns; ++c) {
      if (!std::isnan(message.data[c])) check->has_data[c] = true;
    }
    ++check->rows;
    on_row(message.data);
  });
}

class Columns {
 public:
  Columns(std::vector<std::string> names, std::vector<bool> has_data)
      : names_(std::move(names)), has_data_(std::move(has_data)) {
    for (std::size_t i = 0; i < names_.size(); ++i) index_[names_[i]] = static_cast<int>(i) + 1;
  }
  /// 1-based column number, 0 when absent.
  int operator[](const std::string& name) const {
    const auto it = index_.find(name);
    return it == index_.end() ? 0 : it->second;
  }
  bool HasData(const std::string& name) const {
    const int c = (*this)[name];
    return c > 0 && static_cast<std::size_t>(c - 1) < has_data_.size() &&
           has_data_[static_cast<std::size_t>(c - 1)];
  }

 private:
  std::vector<std::string> names_;
  std::vector<bool> has_data_;
  std::map<std::string, int> index_;
};

// A plotted coordinate from a row.
using Value = std::function<double(const Row&)>;
// Column `c` (1-based, as Columns numbers them).
Value Col(int c) {
  const auto i = static_cast<std::size_t>(c - 1);
  return [i](const Row& row) { return row[i]; };
}

// The data of one plot: its series, each decimated for the plot's width, written as one file
// of gnuplot data blocks (`index i`). Plotting the table itself drew every row: gnuplot read
// the whole table once per series, and the SVGs held every point.
class PlotData {
 public:
  PlotData(std::string file, std::size_t buckets) : file_(std::move(file)), buckets_(buckets) {}
  /// Adds a series; returns the data it plots, for a `plot` command ("'f' index i using 1:2").
  std::string Add(Value x, Value y) {
    series_.push_back({std::move(x), std::move(y)});
    return fmt::format("{} index {} using 1:2", GpQuote(file_), series_.size() - 1);
  }
  void Start(std::uint64_t rows) {
    decimators_.assign(series_.size(), SeriesDecimator(rows, buckets_));
  }
  void AddRow(const Row& row) {
    for (std::size_t i = 0; i < series_.size(); ++i) {
      decimators_[i].Add(series_[i].x(row), series_[i].y(row));
    }
  }
  /// Writes the blocks into `folder`/file.
  void Write(const fs::path& folder) {
    std::string text;
    auto out = std::back_inserter(text);
    for (std::size_t i = 0; i < decimators_.size(); ++i) {
      if (i > 0) text += "\n\n";  // the next block
      const std::vector<PlotPoint> points = decimators_[i].Finish();
      // gnuplot wants a line in every block: a series without data gets a missing point.
      if (points.empty()) text += "NaN\tNaN\n";
      for (const PlotPoint& p : points) {
        if (std::isnan(p.x)) {
          text += '\n';  // a gap: the line breaks
        } else {
          fmt::format_to(out, "{:.7g}\t{:.7g}\n", p.x, p.y);  // finer than a pixel
        }
      }
    }
    files::WriteFileAtomically(folder / file_, text);
  }

 private:
  struct Series {
    Value x, y;
  };
  std::string file_;
  std::size_t buckets_;
  std::vector<Series> series_;
  std::vector<SeriesDecimator> decimators_;
};

std::string JointsScript(PlotData* d, const Columns& c, const std::string& group,
                         const std::vector<std::string>& joint_names, int joints) {
  // The same margins in both panels, so that their time axes line up.
  std::string s = "set datafile missing 'NaN'\nset multiplot layout 2,1\nset grid\n";
  s += "set lmargin 10\nset rmargin 22\n";
  s += "set key outside right font ',8'\nset xlabel 'time [s]'\n";
  s += fmt::format("set title '{}: positions (solid) and set-points (dashed)'\n", group);
  s += "set ylabel '[rad]'\nplot ";
  const Value t = Col(c["t_s"]);
  std::vector<std::string> series;
  for (int j = 0; j < joints; ++j) {
    const std::string name = j < static_cast<int>(joint_names.size())
                                 ? joint_names[static_cast<std::size_t>(j)]
                                 : fmt::format("q{}", j);
    const std::string q = fmt::format("{}_q{}", group, j), ref = fmt::format("{}_qref{}", group, j);
    if (c[q] > 0) {
      series.push_back(fmt::format("{} with lines lw 1.5 lc rgb '{}' title {}",
                                   d->Add(t, Col(c[q])), Colour(static_cast<std::size_t>(j)),
                                   GpQuote(name)));
    }
    if (c.HasData(ref)) {
      series.push_back(fmt::format("{} with lines dt 2 lc rgb '{}' notitle", d->Add(t, Col(c[ref])),
                                   Colour(static_cast<std::size_t>(j))));
    }
  }
  for (std::size_t i = 0; i < series.size(); ++i) s += (i ? ", \\\n  " : "") + series[i];
  s += "\n";
  s += fmt::format("set title '{}: velocities'\nset ylabel '[rad/s]'\nplot ", group);
  series.clear();
  for (int j = 0; j < joints; ++j) {
    const std::string qd = fmt::format("{}_qd{}", group, j);
    if (c[qd] > 0) {
      series.push_back(fmt::format("{} with lines lw 1 lc rgb '{}' notitle", d->Add(t, Col(c[qd])),
                                   Colour(static_cast<std::size_t>(j))));
    }
  }
  for (std::size_t i = 0; i < series.size(); ++i) s += (i ? ", \\\n  " : "") + series[i];
  s += "\nunset multiplot\n";
  return s;
}

std::string TimingScript(PlotData* d, const Columns& c, double period_s) {
  std::string s = "set datafile missing 'NaN'\nset grid\nset key top right\n";
  s += "set xlabel 'time [s]'\nset ylabel '[us]'\nset yrange [0:*]\n";
  s += fmt::format(
      "set title 'loop timing (period {:g} us; crosses: the end of cycles that overran)'\n",
      period_s * 1e6);
  const Value t = Col(c["t_s"]);
  const auto wake = static_cast<std::size_t>(c["wake_latency_us"] - 1);
  const auto compute = static_cast<std::size_t>(c["compute_us"] - 1);
  const auto overrun = static_cast<std::size_t>(c["overrun"] - 1);
  const Value overran = [=](const Row& r) { return r[overrun] > 0 ? r[wake] + r[compute] : kNaN; };
  // One Add after the other: a function's arguments are evaluated in no given order.
  const std::string wake_data = d->Add(t, Col(c["wake_latency_us"]));
  const std::string compute_data = d->Add(t, Col(c["compute_us"]));
  const std::string overrun_data = d->Add(t, overran);
  s += fmt::format(
      "plot {} with lines lw 1 lc rgb '#0033cc' title 'wake-up latency', \\\n"
      "  {} with lines lw 1 lc rgb '#cc0000' title 'compute time', \\\n"
      "  {} with points pt 2 ps 1.2 lc rgb '#000000' title 'overrun'\n",
      wake_data, compute_data, overrun_data);
  return s;
}

std::string StateScript(PlotData* d, const Columns& c, const json& state_names) {
  std::string s = "set grid\nset xlabel 'time [s]'\nset title 'supervisor state'\n";
  std::string tics;
  for (std::size_t i = 0; i < state_names.size(); ++i) {
    tics += fmt::format("{}{} {}", i ? ", " : "", GpQuote(state_names[i].get<std::string>()), i);
  }
  s += fmt::format("set ytics ({})\nset yrange [-0.5:{}]\n", tics,
                   static_cast<double>(state_names.size()) - 0.5);
  s += fmt::format("plot {} with steps lw 2 lc rgb '#3366aa' notitle\n",
                   d->Add(Col(c["t_s"]), Col(c["state"])));
  return s;
}

// The features' paths in each eye against their targets (crosses; a target held is one cross).
std::string FeaturePathsScript(PlotData* d, const Columns& c, int markers) {
  std::vector<std::string> panels;
  for (const char* eye : {"l", "r"}) {
    std::string panel =
        fmt::format("set title '{} eye: features (lines) and targets (crosses)'\nplot ",
                    eye[0] == 'l' ? "left" : "right");
    std::vector<std::string> series;
    for (int m = 0; m < markers; ++m) {
      const std::string u = fmt::format("m{}_{}_u", m, eye), v = fmt::format("m{}_{}_v", m, eye);
      const char* colour = Colour(static_cast<std::size_t>(m));
      if (c.HasData(u) && c.HasData(v)) {
        series.push_back(fmt::format("{} with lines lw 1.5 lc rgb '{}' title 'marker {}'",
                                     d->Add(Col(c[u]), Col(c[v])), colour, m));
      }
      // A marker the task does not control has no target (NaN): no crosses.
      if (c.HasData(u + "_target") && c.HasData(v + "_target")) {
        series.push_back(fmt::format("{} with points pt 2 ps 1.5 lc rgb '{}' notitle",
                                     d->Add(Col(c[u + "_target"]), Col(c[v + "_target"])), colour));
      }
    }
    if (series.empty()) continue;  // no data in this eye
    for (std::size_t i = 0; i < series.size(); ++i) panel += (i ? ", \\\n  " : "") + series[i];
    panels.push_back(panel + "\n");
  }
  std::string s = "set datafile missing 'NaN'\nset grid\n";
  s += fmt::format("set multiplot layout 1,{}\n", std::max<std::size_t>(panels.size(), 1));
  s += "set yrange [*:*] reverse\nset size ratio -1\nset xlabel 'u [px]'\nset ylabel 'v [px]'\n";
  s += "set key outside bottom center horizontal font ',8'\n";
  for (const std::string& panel : panels) s += panel;
  s += "unset multiplot\n";
  return s;
}

// The RMS of a row's errors over those it has (a feature without a target has none), and each.
std::string ErrorScript(PlotData* d, const Columns& c, const std::vector<std::string>& errors) {
  std::vector<std::size_t> columns;
  for (const std::string& e : errors) columns.push_back(static_cast<std::size_t>(c[e] - 1));
  const Value rms = [columns](const Row& r) {
    double sum = 0.0;
    int n = 0;
    for (std::size_t i : columns) {
      if (std::isnan(r[i])) continue;
      sum += r[i] * r[i];
      ++n;
    }
    return n > 0 ? std::sqrt(sum / n) : kNaN;
  };
  const Value t = Col(c["t_s"]);
  std::string s = "set datafile missing 'NaN'\nset grid\nset xlabel 'time [s]'\n";
  s += "set ylabel 'image error [px]'\nset key top right\nset title 'feature errors'\n";
  s += fmt::format("plot {} with lines lw 2 lc rgb '#cc0000' title 'RMS'", d->Add(t, rms));
  for (std::size_t i : columns) {
    s += fmt::format(", \\\n  {} with lines lw 0.5 lc rgb '#bbbbbb' notitle",
                     d->Add(t, [i](const Row& r) { return std::abs(r[i]); }));
  }
  s += "\n";
  return s;
}

}  // namespace

bool IsRecording(const fs::path& run_dir) {
  return fs::exists(run_dir / kMetaFile);
}

ReportFiles WriteRecordingReport(const fs::path& run_dir, const RecordingReportProgress& progress) {
  ReportFiles files;
  const fs::path meta_path = run_dir / kMetaFile;
  json meta;
  {
    std::ifstream in(meta_path);
    if (!in) throw std::runtime_error(fmt::format("cannot read '{}'", meta_path.string()));
    meta = json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (meta.is_discarded() || !meta.is_object()) {
      throw std::runtime_error(fmt::format("{}: not a JSON object", meta_path.string()));
    }
  }
  auto relative = [&](const fs::path& p) { return fs::relative(p, run_dir).string(); };
  const std::string data_name = meta.value("data", std::string(app::kRecordingTable));
  const std::string mcap_name = meta.value("mcap", std::string(app::kRecordingMcap));
  fs::path table = run_dir / data_name;
  // Without the table, the MCAP file's telemetry is the same rows.
  std::unique_ptr<ros2::McapReader> mcap;
  if (!fs::exists(table) && !fs::exists(table.string() + ".partial") &&
      fs::exists(run_dir / mcap_name)) {
    mcap = std::make_unique<ros2::McapReader>(run_dir / mcap_name);
    table = run_dir / mcap_name;
  } else if (!fs::exists(table)) {
    const fs::path unfinished = fs::path(table.string() + ".partial");
    if (!fs::exists(unfinished)) {
      throw std::runtime_error(fmt::format("{}: no {} (nor {}.partial, nor {})", run_dir.string(),
                                           data_name, data_name, mcap_name));
    }
    table = unfinished;
    files.warnings.push_back(fmt::format(
        "the recording was not finished (the daemon stopped without stopping it?): plotted from "
        "{}, which may end with a part of a row",
        relative(table)));
  }
  const std::vector<std::string> names = mcap ? McapColumns(*mcap) : ReadHeader(table);
  // The rows, from the table or the MCAP file.
  const auto read_rows = [&](std::uint64_t max_rows, const std::string& what, TableCheck* check,
                             const auto& on_row) {
    if (mcap) {
      ReadMcapRows(*mcap, names.size(), max_rows, check, on_row);
    } else {
      ReadRows(table, names.size(), max_rows, what, progress, check, on_row);
    }
  };

  // What the table holds, as it is (recording.json says what was written, not what is left):
  // its rows, which columns hold data, what is malformed.
  const std::string table_name = relative(table);
  if (progress) {
    progress(fmt::format("reading {} ({:.1f} MB)", table_name,
                         static_cast<double>(fs::file_size(table)) / 1e6));
  }
  TableCheck check;
  read_rows(std::numeric_limits<std::uint64_t>::max(), "checking " + table_name, &check,
            [](const Row&) {});
  const std::uint64_t rows = check.rows;
  if (check.cut_line != 0) {
    files.warnings.push_back(fmt::format(
        "{} is truncated: its last line (line {}) ends without a newline, in the middle of a row; "
        "that row is left out",
        table_name, check.cut_line));
  }
  if (check.bad_rows != 0) {
    std::string lines;
    for (const std::string& b : check.bad) lines += (lines.empty() ? "" : "; ") + b;
    files.warnings.push_back(
        fmt::format("{} has {} malformed row{} (left out): {}{}", table_name, check.bad_rows,
                    check.bad_rows == 1 ? "" : "s", lines,
                    check.bad_rows > check.bad.size()
                        ? fmt::format("; and {} more", check.bad_rows - check.bad.size())
                        : std::string()));
  }
  if (meta.contains("records_written") && meta["records_written"].is_number_unsigned()) {
    const auto written = meta["records_written"].get<std::uint64_t>();
    if (written != rows) {
      files.warnings.push_back(fmt::format(
          "recording.json says {} rows were written, {} holds {}{}", written, table_name, rows,
          rows < written ? fmt::format(": {} rows are missing (the file was cut?)", written - rows)
                         : std::string()));
    }
  }
  const Columns c(names, check.has_data);
  for (const char* required : {"t_s", "state", "wake_latency_us", "compute_us", "overrun"}) {
    if (c[required] == 0) {
      throw std::runtime_error(fmt::format("{}: no column '{}'", table.string(), required));
    }
  }
  if (rows == 0) {
    // Nothing to plot (gnuplot would fail on it): say so.
    files.warnings.push_back(fmt::format("{} has no rows: no plots", table.string()));
  }

  const fs::path plots = run_dir / "plots";
  struct Plot {
    std::string tag, script, size;
    std::unique_ptr<PlotData> data;
  };
  std::vector<Plot> todo;
  // A plot's data, decimated for its width in pixels (`size` "W,H").
  auto data_for = [&](const std::string& tag, const std::string& size) {
    const std::size_t width = std::stoul(size.substr(0, size.find(',')));
    todo.push_back({tag, "", size, std::make_unique<PlotData>(tag + ".dat", width)});
    return todo.back().data.get();
  };
  auto plot = [&](const std::string& script) {
    todo.back().script = script;
    return relative(plots / (todo.back().tag + ".png"));
  };

  const double period_s = meta.value("period_s", 0.0);
  const int every = meta.value("every_n_cycles", 1);
  std::string md = "# cubreachd recording\n\n";
  // First what is wrong with the data, so that nobody reads the plots without knowing.
  for (const std::string& w : files.warnings) md += "> **Warning:** " + w + "\n\n";
  std::string dropped = "an unknown number of rows dropped";
  if (meta.contains("records_dropped")) {
    const auto n = meta["records_dropped"].get<std::uint64_t>();
    dropped = n == 0 ? "no row dropped by the recorder"
                     : fmt::format("{} rows dropped (the writer fell behind)", n);
  }
  md += fmt::format(
      "Recorded by cubreachd on the **{}** backend (config `{}`), from {} to {} (UTC): {} rows "
      "in the table, {} (period {:g} s); {}.{}\n\n",
      meta.value("backend", std::string("?")), meta.value("config_file", std::string("?")),
      meta.value("start_utc", std::string("?")), meta.value("stop_utc", std::string("?")), rows,
      every == 1 ? std::string("one per cycle") : fmt::format("one every {} cycles", every),
      period_s, dropped,
      meta.value("complete", false) ? "" : " **The recording is not complete.**");
  if (meta.contains("error")) {
    md += fmt::format("The writer failed: {}\n\n", meta["error"].get<std::string>());
  }
  md += fmt::format(
      "Data: `{}` (tab-separated, a \"# \" header of column names; units in "
      "`recording.json`). The plots show at most a few points per pixel column (each column's "
      "first, last, least and greatest), their data in `plots/*.dat`.\n\n",
      table_name);

  if (rows == 0) {
    md += "The recording has no rows: no plots.\n\n";
    files.markdown = run_dir / "report.md";
    files::WriteFileAtomically(files.markdown, md);
    return files;
  }

  md += "## Joints\n\n";
  for (const json& group : meta.value("groups", json::array())) {
    const std::string name = group.value("name", std::string("?"));
    std::vector<std::string> joint_names;
    for (const json& n : group.value("joint_names", json::array())) {
      joint_names.push_back(n.get<std::string>());
    }
    const int joints = group.value("recorded_joints", 0);
    if (joints == 0) continue;
    PlotData* d = data_for("joints-" + name, "1100,700");
    const std::string png = plot(JointsScript(d, c, name, joint_names, joints));
    bool setpoints = false;
    for (int j = 0; j < joints; ++j)
      setpoints = setpoints || c.HasData(fmt::format("{}_qref{}", name, j));
    md += fmt::format("### {}\n\n{} of {} joints recorded{}.\n\n![{}]({})\n\n", name, joints,
                      group.value("joints", joints),
                      setpoints ? "" : "; no set-points (the daemon commanded no positions)", name,
                      png);
  }

  md += "## Loop\n\n";
  {
    PlotData* d = data_for("loop-timing", "1000,450");
    md += fmt::format("![timing]({})\n\n", plot(TimingScript(d, c, period_s)));
  }
  {
    PlotData* d = data_for("state", "1000,350");
    md += fmt::format("![state]({})\n\n",
                      plot(StateScript(d, c, meta.value("state_names", json::array()))));
  }

  md += "## Features\n\n";
  int markers = 0;
  while (c[fmt::format("m{}_l_u", markers)] > 0) ++markers;
  std::vector<std::string> errors;
  bool features = false;
  for (int m = 0; m < markers; ++m) {
    for (const char* eye : {"l", "r"}) {
      for (const char* uv : {"u", "v"}) {
        const std::string f = fmt::format("m{}_{}_{}", m, eye, uv);
        features = features || c.HasData(f) || c.HasData(f + "_target");
        if (c.HasData(f + "_error")) errors.push_back(f + "_error");
      }
    }
  }
  if (features) {
    PlotData* d = data_for("features", "1100,520");
    md += fmt::format("![features]({})\n\n", plot(FeaturePathsScript(d, c, markers)));
  }
  if (!errors.empty()) {
    PlotData* d = data_for("errors", "900,450");
    md += fmt::format("![errors]({})\n\n", plot(ErrorScript(d, c, errors)));
    md +=
        "RMS: over the features that have a target in that row (a marker the task does not "
        "control has none).\n\n";
  }
  if (!features && errors.empty()) {
    md +=
        "No feature, target or error data in this recording (the daemon had no vision or model "
        "running): no feature plots.\n\n";
  }

  // The rows once more, into every plot's decimated series (the same rows as counted).
  for (Plot& p : todo) p.data->Start(rows);
  TableCheck again;
  read_rows(rows, "decimating " + table_name, &again, [&](const Row& row) {
    for (Plot& p : todo) p.data->AddRow(row);
  });
  fs::create_directories(plots);
  for (std::size_t i = 0; i < todo.size(); ++i) {
    Plot& p = todo[i];
    if (progress) progress(fmt::format("plot {} of {}: {}", i + 1, todo.size(), p.tag));
    p.data->Write(plots);
    files::WriteFileAtomically(plots / (p.tag + ".gp"), p.script);
    RunGnuplot(plots / (p.tag + ".gp"), plots / p.tag, p.size, p.size, &files);
  }

  files.markdown = run_dir / "report.md";
  files::WriteFileAtomically(files.markdown, md);
  return files;
}

}  // namespace cubreach::report
