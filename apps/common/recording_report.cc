// The report of a cubreachd recording (recording.json + data/cycles.tsv): the same folder
// layout as a demo run's report (plots/*.gp, *.png, *.svg; report.md).

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "apps/common/report.h"
#include "core/atomic_file.h"

namespace cubreach::report {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kMetaFile = "recording.json";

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

// The table's column names (its "# " header line).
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

struct TableScan {
  std::uint64_t rows{0};
  std::vector<bool> has_data;
};

// Which columns hold a value other than NaN (for a recording whose recording.json does not
// say: one that was not finished).
TableScan Scan(const fs::path& table, std::size_t num_columns) {
  TableScan scan;
  scan.has_data.assign(num_columns, false);
  std::ifstream in(table);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    ++scan.rows;
    std::size_t column = 0, begin = 0;
    while (begin <= line.size() && column < num_columns) {
      std::size_t end = line.find('\t', begin);
      if (end == std::string::npos) end = line.size();
      const std::string_view value(line.data() + begin, end - begin);
      if (!value.empty() && value != "NaN") scan.has_data[column] = true;
      ++column;
      begin = end + 1;
    }
  }
  return scan;
}

class Columns {
 public:
  Columns(std::vector<std::string> names, std::vector<bool> has_data)
      : names_(std::move(names)), has_data_(std::move(has_data)) {
    for (std::size_t i = 0; i < names_.size(); ++i) index_[names_[i]] = static_cast<int>(i) + 1;
  }
  /// gnuplot's (1-based) column number, 0 when absent.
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

std::string JointsScript(const std::string& data, const Columns& c, const std::string& group,
                         const std::vector<std::string>& joint_names, int joints) {
  // The same margins in both panels, so that their time axes line up.
  std::string s = "set datafile missing 'NaN'\nset multiplot layout 2,1\nset grid\n";
  s += "set lmargin 10\nset rmargin 22\n";
  s += "set key outside right font ',8'\nset xlabel 'time [s]'\n";
  s += fmt::format("set title '{}: positions (solid) and set-points (dashed)'\n", group);
  s += "set ylabel '[rad]'\nplot ";
  std::vector<std::string> series;
  for (int j = 0; j < joints; ++j) {
    const std::string name = j < static_cast<int>(joint_names.size())
                                 ? joint_names[static_cast<std::size_t>(j)]
                                 : fmt::format("q{}", j);
    const std::string q = fmt::format("{}_q{}", group, j), ref = fmt::format("{}_qref{}", group, j);
    if (c[q] > 0) {
      series.push_back(fmt::format("{} using {}:{} with lines lw 1.5 lc rgb '{}' title {}", data,
                                   c["t_s"], c[q], Colour(static_cast<std::size_t>(j)),
                                   GpQuote(name)));
    }
    if (c.HasData(ref)) {
      series.push_back(fmt::format("{} using {}:{} with lines dt 2 lc rgb '{}' notitle", data,
                                   c["t_s"], c[ref], Colour(static_cast<std::size_t>(j))));
    }
  }
  for (std::size_t i = 0; i < series.size(); ++i) s += (i ? ", \\\n  " : "") + series[i];
  s += "\n";
  s += fmt::format("set title '{}: velocities'\nset ylabel '[rad/s]'\nplot ", group);
  series.clear();
  for (int j = 0; j < joints; ++j) {
    const std::string qd = fmt::format("{}_qd{}", group, j);
    if (c[qd] > 0) {
      series.push_back(fmt::format("{} using {}:{} with lines lw 1 lc rgb '{}' notitle", data,
                                   c["t_s"], c[qd], Colour(static_cast<std::size_t>(j))));
    }
  }
  for (std::size_t i = 0; i < series.size(); ++i) s += (i ? ", \\\n  " : "") + series[i];
  s += "\nunset multiplot\n";
  return s;
}

std::string TimingScript(const std::string& data, const Columns& c, double period_s) {
  std::string s = "set datafile missing 'NaN'\nset grid\nset key top right\n";
  s += "set xlabel 'time [s]'\nset ylabel '[us]'\nset yrange [0:*]\n";
  s += fmt::format(
      "set title 'loop timing (period {:g} us; crosses: the end of cycles that overran)'\n",
      period_s * 1e6);
  s += fmt::format(
      "plot {0} using {1}:{2} with lines lw 1 lc rgb '#0033cc' title 'wake-up latency', \\\n"
      "  {0} using {1}:{3} with lines lw 1 lc rgb '#cc0000' title 'compute time', \\\n"
      "  {0} using {1}:(${4} > 0 ? ${2} + ${3} : 1/0) with points pt 2 ps 1.2 lc rgb '#000000' "
      "title 'overrun'\n",
      data, c["t_s"], c["wake_latency_us"], c["compute_us"], c["overrun"]);
  return s;
}

std::string StateScript(const std::string& data, const Columns& c, const json& state_names) {
  std::string s = "set grid\nset xlabel 'time [s]'\nset title 'supervisor state'\n";
  std::string tics;
  for (std::size_t i = 0; i < state_names.size(); ++i) {
    tics += fmt::format("{}{} {}", i ? ", " : "", GpQuote(state_names[i].get<std::string>()), i);
  }
  s += fmt::format("set ytics ({})\nset yrange [-0.5:{}]\n", tics,
                   static_cast<double>(state_names.size()) - 0.5);
  s += fmt::format("plot {} using {}:{} with steps lw 2 lc rgb '#3366aa' notitle\n", data, c["t_s"],
                   c["state"]);
  return s;
}

// The features' paths in each eye against their targets (the targets' last values: crosses).
std::string FeaturePathsScript(const std::string& data, const Columns& c, int markers) {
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
        series.push_back(
            fmt::format("{} using {}:{} with lines lw 1.5 lc rgb '{}' title 'marker {}'", data,
                        c[u], c[v], colour, m));
      }
      if (c.HasData(u + "_target") && c.HasData(v + "_target")) {
        series.push_back(fmt::format("{} using {}:{} with points pt 2 ps 1.5 lc rgb '{}' notitle",
                                     data, c[u + "_target"], c[v + "_target"], colour));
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

// RMS over the error columns that hold data, and each of them.
std::string ErrorScript(const std::string& data, const Columns& c,
                        const std::vector<std::string>& errors) {
  std::string sum;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    sum += fmt::format("{}${}**2", i ? " + " : "", c[errors[i]]);
  }
  std::string s = "set datafile missing 'NaN'\nset grid\nset xlabel 'time [s]'\n";
  s += "set ylabel 'image error [px]'\nset key top right\nset title 'feature errors'\n";
  s +=
      fmt::format("plot {} using {}:(sqrt(({}) / {})) with lines lw 2 lc rgb '#cc0000' title 'RMS'",
                  data, c["t_s"], sum, errors.size());
  for (std::size_t i = 0; i < errors.size(); ++i) {
    s += fmt::format(", \\\n  {} using {}:(abs(${})) with lines lw 0.5 lc rgb '#bbbbbb' notitle",
                     data, c["t_s"], c[errors[i]]);
  }
  s += "\n";
  return s;
}

}  // namespace

bool IsRecording(const fs::path& run_dir) {
  return fs::exists(run_dir / kMetaFile);
}

ReportFiles WriteRecordingReport(const fs::path& run_dir) {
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
  const std::string data_name = meta.value("data", std::string("data/cycles.tsv"));
  fs::path table = run_dir / data_name;
  bool partial = false;
  if (!fs::exists(table)) {
    const fs::path unfinished = fs::path(table.string() + ".partial");
    if (!fs::exists(unfinished)) {
      throw std::runtime_error(
          fmt::format("{}: no {} (nor {}.partial)", run_dir.string(), data_name, data_name));
    }
    table = unfinished;
    partial = true;
    files.warnings.push_back(fmt::format(
        "the recording was not finished (the daemon stopped without stopping it?): plotted from "
        "{}, which may end with a part of a row",
        fs::relative(table, run_dir).string()));
  }
  const std::vector<std::string> names = ReadHeader(table);

  // Which columns hold data: recording.json says at stop; otherwise the table is read.
  std::vector<bool> has_data;
  std::uint64_t rows = meta.value("records_written", std::uint64_t{0});
  const json& meta_columns = meta.value("columns", json::array());
  bool known = !partial && meta_columns.size() == names.size();
  for (const json& column : meta_columns) known = known && column.contains("has_data");
  if (known) {
    for (const json& column : meta_columns) has_data.push_back(column["has_data"].get<bool>());
  } else {
    TableScan scan = Scan(table, names.size());
    has_data = std::move(scan.has_data);
    rows = scan.rows;
  }
  const Columns c(names, has_data);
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
  fs::create_directories(plots);
  const std::string data = GpQuote(fs::relative(table, plots).string());
  auto relative = [&](const fs::path& p) { return fs::relative(p, run_dir).string(); };
  auto plot = [&](const std::string& tag, const std::string& script, const char* size) {
    files::WriteFileAtomically(plots / (tag + ".gp"), script);
    RunGnuplot(plots / (tag + ".gp"), plots / tag, size, size, &files);
    return relative(plots / (tag + ".png"));
  };

  const double period_s = meta.value("period_s", 0.0);
  const int every = meta.value("every_n_cycles", 1);
  std::string md = "# cubreachd recording\n\n";
  std::string dropped = "an unknown number of rows dropped";
  if (meta.contains("records_dropped")) {
    const auto n = meta["records_dropped"].get<std::uint64_t>();
    dropped =
        n == 0 ? "no row dropped" : fmt::format("{} rows dropped (the writer fell behind)", n);
  }
  md += fmt::format(
      "Recorded by cubreachd on the **{}** backend (config `{}`), from {} to {} (UTC): {} rows, "
      "{} (period {:g} s); {}.{}\n\n",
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
      "`recording.json`).\n\n",
      relative(table));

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
    const std::string png =
        plot("joints-" + name, JointsScript(data, c, name, joint_names, joints), "1100,700");
    bool setpoints = false;
    for (int j = 0; j < joints; ++j)
      setpoints = setpoints || c.HasData(fmt::format("{}_qref{}", name, j));
    md += fmt::format("### {}\n\n{} of {} joints recorded{}.\n\n![{}]({})\n\n", name, joints,
                      group.value("joints", joints),
                      setpoints ? "" : "; no set-points (the daemon commanded no positions)", name,
                      png);
  }

  md += "## Loop\n\n";
  md += fmt::format("![timing]({})\n\n",
                    plot("loop-timing", TimingScript(data, c, period_s), "1000,450"));
  md += fmt::format(
      "![state]({})\n\n",
      plot("state", StateScript(data, c, meta.value("state_names", json::array())), "1000,350"));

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
    md += fmt::format("![features]({})\n\n",
                      plot("features", FeaturePathsScript(data, c, markers), "1100,520"));
  }
  if (!errors.empty()) {
    md += fmt::format("![errors]({})\n\n", plot("errors", ErrorScript(data, c, errors), "900,450"));
  }
  if (!features && errors.empty()) {
    md +=
        "No feature, target or error data in this recording (the daemon had no vision or model "
        "running): no feature plots.\n\n";
  }

  if (!files.warnings.empty()) {
    md += "## Notes\n\n";
    for (const auto& w : files.warnings) md += "- " + w + "\n";
  }
  files.markdown = run_dir / "report.md";
  files::WriteFileAtomically(files.markdown, md);
  return files;
}

}  // namespace cubreach::report
