#include "apps/common/report.h"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "core/atomic_file.h"

namespace cubreach::report {

namespace fs = std::filesystem;
using control::FeatureIndex;
using control::kNumMarkers;
using nlohmann::json;

namespace {

std::string Number(double v) {
  if (!std::isfinite(v)) return "NaN";
  return fmt::format("{:.6g}", v);
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("cannot read '{}'", path.string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A shell word for a path.
std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  return q + "'";
}

// gnuplot's string literal (single quotes; a quote is doubled).
std::string GpString(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    q += c;
    if (c == '\'') q += '\'';
  }
  return q + "'";
}

const char* kEyeNames[2] = {"left eye", "right eye"};

}  // namespace

std::vector<std::string> ReachTelemetryColumns() {
  std::vector<std::string> c{"t_s",  "mode",      "phase",    "servo",
                             "gaze", "new_frame", "error_px", "rms_px"};
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int e = 0; e < 2; ++e) {
      const char* eye = e == 0 ? "l" : "r";
      for (const char* what : {"est", "target", "meas"}) {
        c.push_back(fmt::format("m{}_{}_u_{}", m, eye, what));
        c.push_back(fmt::format("m{}_{}_v_{}", m, eye, what));
      }
      c.push_back(fmt::format("m{}_{}_weight", m, eye));
    }
  }
  for (int j = 0; j < 7; ++j) c.push_back(fmt::format("q{}", j));
  for (int j = 0; j < 7; ++j) c.push_back(fmt::format("q{}_cmd", j));
  return c;
}

void WriteTable(const fs::path& path, const std::vector<std::string>& columns,
                const std::vector<std::vector<double>>& rows) {
  std::string text = "#";
  for (const auto& c : columns) text += " " + c;
  text += "\n";
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i > 0) text += '\t';
      text += Number(row[i]);
    }
    text += '\n';
  }
  fs::create_directories(path.parent_path());
  files::WriteFileAtomically(path, text);
}

fs::path WriteReachTelemetry(const fs::path& run_dir, int index,
                             const std::vector<control::TelemetryRecord>& records) {
  const fs::path path = run_dir / "data" / fmt::format("reach-{:02d}.tsv", index);
  std::vector<std::vector<double>> rows;
  rows.reserve(records.size());
  // From the servo's start (the head moving back to the fixed pose comes before).
  std::size_t first = 0;
  while (first < records.size() && records[first].phase != control::Phase::kServoing) ++first;
  if (first == records.size()) first = 0;
  const std::int64_t t0 = records.empty() ? 0 : records[first].time_ns;
  for (std::size_t k = first; k < records.size(); ++k) {
    const control::TelemetryRecord& r = records[k];
    std::vector<double> row{static_cast<double>(r.time_ns - t0) * 1e-9,
                            static_cast<double>(r.mode),
                            static_cast<double>(r.phase),
                            static_cast<double>(r.servo),
                            static_cast<double>(r.gaze),
                            r.new_frame ? 1.0 : 0.0,
                            r.error_px,
                            r.rms_px};
    for (int m = 0; m < kNumMarkers; ++m) {
      for (int e = 0; e < 2; ++e) {
        const auto iu = static_cast<std::size_t>(FeatureIndex(m, 2 * e));
        row.push_back(r.estimate[iu]);
        row.push_back(r.estimate[iu + 1]);
        row.push_back(r.target[iu]);
        row.push_back(r.target[iu + 1]);
        row.push_back(r.measured[iu]);
        row.push_back(r.measured[iu + 1]);
        row.push_back(r.weights[iu]);
      }
    }
    for (double q : r.arm) row.push_back(q);
    for (double q : r.arm_command) row.push_back(q);
    rows.push_back(std::move(row));
  }
  WriteTable(path, ReachTelemetryColumns(), rows);
  return path;
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  std::vector<unsigned char> png;
  if (image.empty() || !cv::imencode(".png", image, png)) {
    throw std::runtime_error(fmt::format("cannot encode '{}' as PNG", path.string()));
  }
  fs::create_directories(path.parent_path());
  files::WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

void WriteSummary(const fs::path& run_dir, const json& summary) {
  fs::create_directories(run_dir);
  files::WriteFileAtomically(run_dir / "summary.json", summary.dump(2) + "\n");
}

json ReadSummary(const fs::path& run_dir) {
  const fs::path path = run_dir / "summary.json";
  try {
    return json::parse(ReadText(path));
  } catch (const json::exception& e) {  // parse errors, and numbers beyond double's range
    throw std::runtime_error(fmt::format("{}: {}", path.string(), e.what()));
  }
}

// Runs a gnuplot script twice, for a PNG and an SVG of the same plot; each output is written
// under a temporary name and renamed, so a reader never sees half a picture.
void RunGnuplot(const fs::path& script_path, const fs::path& out_path, const std::string& png_size,
                const std::string& svg_size, ReportFiles* files) {
  // Absolute: gnuplot runs in the script's folder, where a relative run folder (the demo's
  // default runs/demo-…) would name paths that do not exist.
  const fs::path script = fs::absolute(script_path);
  const fs::path out_base = fs::absolute(out_path);
  for (const auto& [terminal, ext, size] :
       {std::tuple{"pngcairo noenhanced font 'Sans,10'", ".png", png_size},
        std::tuple{"svg noenhanced font 'Sans,10' background rgb 'white'", ".svg", svg_size}}) {
    const fs::path out = fs::path(out_base.string() + ext);
    const fs::path tmp = fs::path(out.string() + ".tmp");
    const fs::path err = fs::path(script.string() + ".err");
    const std::string preamble = fmt::format("set terminal {} size {}; set output {}", terminal,
                                             size, GpString(tmp.string()));
    const std::string command =
        fmt::format("cd {} && gnuplot -e {} {} 2> {}", Quote(script.parent_path().string()),
                    Quote(preamble), Quote(script.filename().string()), Quote(err.string()));
    const int status = std::system(command.c_str());
    if (status != 0 || !fs::exists(tmp)) {
      std::string message = fs::exists(err) ? ReadText(err) : std::string{};
      fs::remove(tmp);
      if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
        throw std::runtime_error("gnuplot is not installed (Debian: gnuplot-nox)");
      }
      throw std::runtime_error(fmt::format("gnuplot failed on '{}': {}", script.string(), message));
    }
    fs::remove(err);
    fs::rename(tmp, out);
    files->plots.push_back(fs::path(out_path.string() + ext));  // as the caller named it
  }
}

namespace {

void WriteScript(const fs::path& path, const std::string& body) {
  files::WriteFileAtomically(path, body);
}

// Column number (1-based, gnuplot's) of a reach telemetry column.
int Col(const std::string& name) {
  static const std::vector<std::string> columns = ReachTelemetryColumns();
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return static_cast<int>(i) + 1;
  }
  throw std::logic_error("no column " + name);
}

// D3.5 Fig. 8–9: the features' paths in both eyes against their targets.
std::string PathsScript(const std::string& data, int width, int height,
                        const std::vector<std::string>& names) {
  std::string s;
  s += "set datafile missing 'NaN'\nset multiplot layout 1,2\n";
  s += fmt::format("set xrange [0:{}]\nset yrange [{}:0]\nset size ratio -1\n", width, height);
  s += "set xlabel 'u [px]'\nset ylabel 'v [px]'\nset key outside bottom center horizontal font "
       "',8'\n";
  s += "set grid lc rgb '#dddddd'\n";
  const char* colours[] = {"#1b9e77", "#7570b3", "#d95f02", "#e7298a", "#66a61e"};
  for (int e = 0; e < 2; ++e) {
    const char* eye = e == 0 ? "l" : "r";
    s += fmt::format("set title '{}'\n", kEyeNames[e]);
    s += "plot ";
    for (int m = 0; m < kNumMarkers; ++m) {
      const int cu = Col(fmt::format("m{}_{}_u_est", m, eye)),
                cv = Col(fmt::format("m{}_{}_v_est", m, eye));
      const int tu = Col(fmt::format("m{}_{}_u_target", m, eye)),
                tv = Col(fmt::format("m{}_{}_v_target", m, eye)),
                tw = Col(fmt::format("m{}_{}_weight", m, eye));
      const std::string name = m < static_cast<int>(names.size())
                                   ? names[static_cast<std::size_t>(m)]
                                   : fmt::format("marker {}", m);
      s += fmt::format("{} using {}:{} with lines lw 1.5 lc rgb '{}' title '{}', \\\n  ",
                       GpString(data), cu, cv, colours[m], name);
      // Start (first row) and end (last row) positions: green circles as in D3.5.
      s += fmt::format(
          "{} every ::0::0 using {}:{} with points pt 6 ps 1.2 lc rgb '#009900' notitle, \\\n  ",
          GpString(data), cu, cv);
      s += fmt::format(
          "'< tail -n 1 {}' using {}:{} with points pt 7 ps 1.0 lc rgb '#009900' notitle, \\\n  ",
          data, cu, cv);
      // A marker the task does not control (weight 0) has no target: no cross at (0, 0).
      s += fmt::format(
          "'< tail -n 1 {}' using (${} > 0 ? ${} : 1/0):{} with points pt 2 ps 2.0 lw 2 lc rgb "
          "'#0033cc' {}{}",
          data, tw, tu, tv, m == 0 ? "title 'targets'" : "notitle",
          m + 1 < kNumMarkers ? ", \\\n  " : "\n");
    }
  }
  s += "unset multiplot\n";
  return s;
}

// D3.5 Fig. 10: the error's convergence.
std::string ErrorScript(const std::string& data, double converged_px) {
  std::string s;
  s += "set datafile missing 'NaN'\nset logscale y\nset grid\n";
  s += "set xlabel 'time since the servo started [s]'\nset ylabel 'image error [px]'\n";
  s += "set key top right\n";
  s += fmt::format(
      "plot {} using 1:($4==1||$4==2 ? ${} : 1/0) with lines lw 2 lc rgb '#cc0000' title 'largest "
      "point error', \\\n",
      GpString(data), Col("error_px"));
  s += fmt::format(
      "  {} using 1:($4==1||$4==2 ? ${} : 1/0) with lines lw 1.5 lc rgb '#0033cc' title 'RMS', "
      "\\\n",
      GpString(data), Col("rms_px"));
  s += fmt::format("  {} with lines dt 2 lc rgb '#444444' title 'converged ({} px)'\n",
                   Number(converged_px), Number(converged_px));
  return s;
}

std::string JointCoverageScript(const std::string& data, const std::vector<std::string>& joints) {
  std::string s = "set multiplot layout 2,3\nset style fill solid 0.6\nset ylabel 'poses'\n";
  for (int j = 0; j < 6; ++j) {
    const std::string name = j < static_cast<int>(joints.size())
                                 ? joints[static_cast<std::size_t>(j)]
                                 : fmt::format("q{}", j);
    s +=
        fmt::format("set title '{}'\nset xlabel '[deg]'\nbin(x) = 2.5*floor(x/2.5) + 1.25\n", name);
    s += fmt::format(
        "plot {} using (bin(${}*180/pi)):(1.0) smooth frequency with boxes lc rgb '#3366aa' "
        "notitle\n",
        GpString(data), j + 2);
  }
  s += "unset multiplot\n";
  return s;
}

std::string ImageCoverageScript(const std::string& dataset, int width, int height) {
  // babble.dat columns: pose marker eyes q0..q5 px py pz u_left v_left u_right v_right.
  std::string s = "set multiplot layout 1,2\n";
  s += fmt::format(
      "set xrange [0:{}]\nset yrange [{}:0]\nset size ratio -1\nset xlabel 'u [px]'\nset ylabel 'v "
      "[px]'\n",
      width, height);
  s += "set palette defined (0 '#1b9e77', 1 '#7570b3', 2 '#d95f02', 3 '#e7298a', 4 '#66a61e')\nset "
       "cbrange [0:4]\nunset colorbox\n";
  for (int e = 0; e < 2; ++e) {
    const int cu = e == 0 ? 13 : 15, bit = e == 0 ? 1 : 2;
    s += fmt::format("set title 'markers seen while babbling, {}'\n", kEyeNames[e]);
    s += fmt::format(
        "plot {} using ((int($3) & {}) ? ${} : 1/0):{}:2 with points pt 7 ps 0.15 lc palette "
        "notitle\n",
        GpString(dataset), bit, cu, cu + 1);
  }
  s += "unset multiplot\n";
  return s;
}

std::string AccuracyScript(const std::string& data) {
  std::string s =
      "set style data histograms\nset style histogram clustered gap 1\nset style fill solid 0.7 "
      "border -1\n";
  s += "set ylabel 'RMSE [px]'\nset grid ytics\nset yrange [0:*]\nset key top left\n";
  s += "set title 'forward model accuracy per output'\n";
  s += fmt::format(
      "plot {} using 3:xtic(1) title 'training', '' using 4 title 'held-out', '' using 5 title "
      "'held-out max' lc rgb '#999999'\n",
      GpString(data));
  return s;
}

std::string CurvesScript(const std::string& data) {
  std::string s =
      "set datafile missing 'NaN'\nset logscale y\nset grid\nset xlabel 'epoch'\nset ylabel 'RMSE "
      "[px]'\n";
  s += "set title 'hybrid-rule training (dashed: held-out)'\nset key outside right\n";
  const char* names[] = {"u_L", "v_L", "u_R", "v_R"};
  const char* colours[] = {"#1b9e77", "#d95f02", "#7570b3", "#e7298a"};
  s += "plot ";
  for (int o = 0; o < 4; ++o) {
    s += fmt::format(
        "{} using 1:{} with lines lw 1.5 lc rgb '{}' title '{}', '' using 1:{} with lines dt 2 lc "
        "rgb '{}' notitle{}",
        GpString(data), 2 + 2 * o, colours[o], names[o], 3 + 2 * o, colours[o],
        o < 3 ? ", \\\n  " : "\n");
  }
  return s;
}

std::string ReachesScript(const std::string& data) {
  std::string s =
      "set multiplot layout 1,2\nset style fill solid 0.6\nset grid ytics\nset xlabel 'reach'\n";
  s += "set title 'final image error (truth)'\nset ylabel '[px]'\nset yrange [0:*]\n";
  s += fmt::format("plot {} using 1:3 with boxes lc rgb '#3366aa' notitle\n", GpString(data));
  s += "set title 'hand to pre-grasp point (truth)'\nset ylabel '[mm]'\n";
  s += fmt::format("plot {} using 1:($4*1000) with boxes lc rgb '#aa6633' notitle\n",
                   GpString(data));
  s += "unset multiplot\n";
  return s;
}

// The table from above (world frame: x forward, y left; the robot at the origin, seen from
// behind it): every ball, reached, failed or refused before the arm moved; with workspace tiles,
// each label says which arm's tile reached or tried it ("3/R2": ball 3, the right arm's tile 2;
// "4/L0": the left arm's base).
std::string TableMapScript(const std::string& data, const json& table, bool tiles) {
  std::string s = "set size ratio -1\nset grid lc rgb '#dddddd'\n";
  s += "set xlabel 'y [m] (left of the robot)'\nset ylabel 'x [m] (in front of the robot)'\n";
  s += "set key outside bottom center horizontal\n";
  double x_far = 0.8, y_half = 0.5;
  if (table.is_object()) {
    const double cx = table["top_centre"][0], cy = table["top_centre"][1];
    const double sx = table["top_size"][0], sy = table["top_size"][1];
    s += fmt::format(
        "set object 1 rect from {},{} to {},{} fc rgb '#c8a882' fs solid 0.35 border lc rgb "
        "'#8c6239' behind\n",
        cy - sy / 2, cx - sx / 2, cy + sy / 2, cx + sx / 2);
    x_far = cx + sx / 2 + 0.05;
    y_half = std::max(std::abs(cy - sy / 2), std::abs(cy + sy / 2)) + 0.05;
  }
  // Left of the robot on the left: y decreasing along the axis.
  s += fmt::format("set xrange [{}:{}]\nset yrange [-0.1:{}]\n", y_half, -y_half, x_far);
  s += "set label 1 'robot' at 0,0 point pt 5 ps 2 lc rgb '#333333' offset 1,-1\n";
  // Column 4: 1 reached, 0 failed, 2 refused (not attempted).
  const std::string d = GpString(data);
  s += fmt::format(
      "plot {0} using ($4==1 ? $3 : 1/0):2 with points pt 7 ps 1.6 lc rgb '#1a9641' title "
      "'reached', \\\n  {0} using ($4==0 ? $3 : 1/0):2 with points pt 2 ps 1.8 lw 2 lc rgb "
      "'#d7191c' title 'failed', \\\n  {0} using ($4==2 ? $3 : 1/0):2 with points pt 9 ps 1.8 "
      "lc rgb '#fdae61' title 'refused (unreachable)', \\\n  {0} using 3:2:({1}) "
      "with labels offset 0,1 font ',8' notitle\n",
      d,
      tiles ? "$5 >= 0 ? sprintf('%d/%s%d', $1, $6 > 0 ? 'L' : 'R', $5) : sprintf('%d', $1)"
            : "sprintf('%d', $1)");
  return s;
}

std::string Fmt(const json& j, const char* key, const char* format = "{:.3g}") {
  if (!j.contains(key) || j[key].is_null()) return "–";
  const json& v = j[key];
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  if (v.is_number()) return fmt::format(fmt::runtime(format), v.get<double>());
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

}  // namespace

std::string SummaryMarkdown(const json& summary) {
  std::string md;
  const json& result = summary.value("result", json::object());
  md += "# cubreach demo\n\n";
  md += fmt::format("Scenario **{}**{}; model **{}**; {} of {} reaches succeeded.\n\n",
                    summary.value("scenario", json::object()).value("name", "?"),
                    summary.value("quick", false) ? " (quick run)" : "",
                    summary.value("model", json::object()).value("kind", "?"),
                    result.value("succeeded", 0), result.value("reaches", 0));
  if (summary.contains("timing")) {
    md += "| stage | wall time [s] |\n|---|---|\n";
    for (const auto& [k, v] : summary["timing"].items())
      md += fmt::format("| {} | {:.1f} |\n", k, v.get<double>());
    md += "\n";
  }
  if (summary.contains("model") && summary["model"].contains("outputs")) {
    md +=
        "## Forward model accuracy\n\n| output | rules | training RMSE [px] | held-out RMSE [px] | "
        "held-out max [px] |\n|---|---|---|---|---|\n";
    for (const auto& o : summary["model"]["outputs"]) {
      md += fmt::format("| {} | {} | {} | {} | {} |\n", o.value("name", "?"),
                        Fmt(o, "rules", "{:.0f}"), Fmt(o, "train_rmse_px"), Fmt(o, "check_rmse_px"),
                        Fmt(o, "check_max_px"));
    }
    md += "\n";
  }
  const json tiles = summary.value("tiles", json::array());
  if (tiles.size() > 1) {
    md +=
        "## Workspace tiles\n\nEach tile is the babbling box shifted, babbled at a head looking "
        "at its centre and learnt by a model of its own; a ball goes to the tile whose model "
        "reaches it most centrally in its box, the next when its reach stops short. The left "
        "arm's tiles are the right's mirrored.\n\n| tile | arm | "
        "box shift [deg] | head [deg] | poses "
        "| observations | worst held-out RMSE [px] | babbling [s] | training [s] |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& t : tiles) {
      const json& b = t.value("babbling", json::object());
      const json& m = t.value("model", json::object());
      std::string shift, head;
      for (const auto& v : t.value("shift_deg", json::array()))
        shift += (shift.empty() ? "" : ", ") + fmt::format("{:.0f}", v.get<double>());
      for (const auto& v : t.value("head_deg", json::array()))
        head += (head.empty() ? "" : ", ") + fmt::format("{:.1f}", v.get<double>());
      md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n", t.value("name", "?"),
                        t.value("arm", "right"), shift, head, Fmt(b, "poses", "{:.0f}"),
                        Fmt(b, "observations", "{:.0f}"), Fmt(m, "worst_check_rmse_px", "{:.2f}"),
                        Fmt(b, "wall_s", "{:.1f}"), Fmt(m, "wall_s", "{:.1f}"));
    }
    md += "\n";
  }
  if (summary.contains("reaches")) {
    md +=
        "## Reaches\n\n| # | result | triangulation error [mm] | final image error [px] (servo / "
        "truth) | hand to pre-grasp [mm] | palm to ball centre [mm] | ball moved [mm] | steps | "
        "time [s] |\n";
    md += "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& r : summary["reaches"]) {
      md += fmt::format(
          "| {} | {} ({}) | {} | {} / {} | {} | {} | {} | {} | {} |\n", r.value("index", 0),
          r.value("success", false) ? "reached"
          : r.contains("refused")   ? "UNREACHABLE"
                                    : "FAILED",
          (r.contains("refused") ? std::string("predicted, not attempted")
                                 : r.value("servo", std::string("?"))) +
              (r.contains("tile") ? ", " + r["tile"].get<std::string>() : std::string()),
          Fmt(r, "triangulation_error_mm", "{:.1f}"), Fmt(r, "image_error_px", "{:.2f}"),
          Fmt(r, "true_image_error_px", "{:.2f}"), Fmt(r, "hand_target_distance_mm", "{:.1f}"),
          Fmt(r, "hand_ball_distance_mm", "{:.1f}"), Fmt(r, "ball_displacement_mm", "{:.1f}"),
          Fmt(r, "steps", "{:.0f}"), Fmt(r, "time_s", "{:.2f}"));
    }
    md += "\n";
  }
  return md;
}

ReportFiles WriteReport(const fs::path& run_dir) {
  ReportFiles files;
  const json summary = ReadSummary(run_dir);
  const json tiles = summary.value("tiles", json::array());
  const fs::path plots = run_dir / "plots";
  fs::create_directories(plots);
  const int width = summary.value("cameras", json::object()).value("width", 320);
  const int height = summary.value("cameras", json::object()).value("height", 240);
  std::vector<std::string> marker_names;
  for (const auto& n : summary.value("markers", json::array()))
    marker_names.push_back(n.get<std::string>());

  std::string md = SummaryMarkdown(summary);
  auto relative = [&](const fs::path& p) { return fs::relative(p, run_dir).string(); };

  // Reaches: paths and convergence, and the pictures the session wrote.
  const double converged_px = summary.value("servo", json::object()).value("converged_px", 0.5);
  for (const auto& r : summary.value("reaches", json::array())) {
    const int index = r.value("index", 0);
    const std::string tag = fmt::format("reach-{:02d}", index);
    const fs::path data = run_dir / "data" / (tag + ".tsv");
    if (r.contains("refused")) {
      md += fmt::format("### Reach {}\n\nNot attempted, {}.\n\n", index,
                        r["refused"].get<std::string>());
      continue;
    }
    if (!fs::exists(data)) {
      files.warnings.push_back(
          fmt::format("{} is missing: no plots for reach {}", data.string(), index));
      continue;
    }
    const std::string data_rel = fs::relative(data, plots).string();
    md += fmt::format("### Reach {}\n\n", index);
    if (r.contains("pictures")) {
      for (const char* when : {"start", "end"}) {
        if (!r["pictures"].contains(when)) continue;
        md += fmt::format("{} pose:\n\n", when);
        for (const auto& [what, file] : r["pictures"][when].items()) {
          md += fmt::format("![{} {}]({}) ", when, what, file.get<std::string>());
        }
        md += "\n\n";
      }
    }
    WriteScript(plots / (tag + "-paths.gp"), PathsScript(data_rel, width, height, marker_names));
    RunGnuplot(plots / (tag + "-paths.gp"), plots / (tag + "-paths"), "1100,520", "1100,520",
               &files);
    WriteScript(plots / (tag + "-error.gp"), ErrorScript(data_rel, converged_px));
    RunGnuplot(plots / (tag + "-error.gp"), plots / (tag + "-error"), "800,450", "800,450", &files);
    md += fmt::format("Feature paths against their targets (D3.5 Fig. 8–9):\n\n![paths]({})\n\n",
                      relative(plots / (tag + "-paths.png")));
    md += fmt::format("Convergence of the error (D3.5 Fig. 10):\n\n![error]({})\n\n",
                      relative(plots / (tag + "-error.png")));
  }
  if (!summary.value("reaches", json::array()).empty()) {
    std::vector<std::vector<double>> rows;
    for (const auto& r : summary["reaches"]) {
      const json& p = r.value("p_world_ball", json::array());
      if (p.size() < 2) continue;
      const double result = r.value("success", false) ? 1.0 : r.contains("refused") ? 2.0 : 0.0;
      // Column 5: the tile (its index among its arm's tiles), -1 none; column 6: its arm (1 left).
      double tile = -1.0, left = 0.0;
      std::map<std::string, int> per_arm;
      for (std::size_t t = 0; t < tiles.size(); ++t) {
        const std::string arm = tiles[t].value("arm", "right");
        const int within = per_arm[arm]++;
        if (r.value("tile", std::string()) != tiles[t].value("name", std::string())) continue;
        tile = within;
        left = arm == "left" ? 1.0 : 0.0;
      }
      rows.push_back(
          {r.value("index", 0.0), p[0].get<double>(), p[1].get<double>(), result, tile, left});
    }
    WriteTable(run_dir / "data" / "table-map.tsv",
               {"index", "x_m", "y_m", "result", "tile", "left_arm"}, rows);
    WriteScript(
        plots / "table-map.gp",
        TableMapScript("../data/table-map.tsv", summary.value("table", json()), tiles.size() > 1));
    RunGnuplot(plots / "table-map.gp", plots / "table-map", "700,600", "700,600", &files);
    md += fmt::format(
        "## The table from above\n\nEach ball where it lay: reached, failed (the reaches' table "
        "says how) or refused before the arm moved (the model knows no posture for it){}.\n\n"
        "![table map]({})\n\n",
        tiles.size() > 1 ? "; labelled ball/arm and tile: R the right arm's, L the left's, the "
                           "tile's number among its arm's in the tiles' table (0 the base)"
                         : "",
        relative(plots / "table-map.png"));
  }
  if (summary.value("reaches", json::array()).size() > 1) {
    std::vector<std::vector<double>> rows;
    // A reach refused before the arm moved has null errors.
    auto number = [](const json& r, const char* key) {
      return r.contains(key) && r[key].is_number() ? r[key].get<double>() : std::nan("");
    };
    for (const auto& r : summary["reaches"]) {
      rows.push_back({r.value("index", 0.0), r.value("success", false) ? 1.0 : 0.0,
                      number(r, "true_image_error_px"),
                      number(r, "hand_target_distance_mm") / 1000.0});
    }
    WriteTable(run_dir / "data" / "reaches.tsv",
               {"index", "success", "true_image_error_px", "hand_target_m"}, rows);
    WriteScript(plots / "reaches.gp", ReachesScript("../data/reaches.tsv"));
    RunGnuplot(plots / "reaches.gp", plots / "reaches", "1000,400", "1000,400", &files);
    md += fmt::format("## All reaches\n\n![reaches]({})\n\n", relative(plots / "reaches.png"));
  }

  // Babbling coverage.
  md += "## Babbling\n\n";
  if (summary.contains("babbling")) {
    const json& b = summary["babbling"];
    md += fmt::format("{} poses, {} marker observations", b.value("poses", 0),
                      b.value("observations", 0));
    if (b.contains("box_cell_fraction"))
      md += fmt::format(", joint box cells filled {:.0f} %",
                        100.0 * b["box_cell_fraction"].get<double>());
    md += ".\n\n";
    if (b.contains("coverage_text"))
      md += "```\n" + b["coverage_text"].get<std::string>() + "\n```\n\n";
  }
  const fs::path poses = run_dir / "data" / "babbling_poses.tsv";
  if (fs::exists(poses)) {
    std::vector<std::string> joints;
    for (const auto& n : summary.value("joint_names", json::array()))
      joints.push_back(n.get<std::string>());
    WriteScript(plots / "babbling-joints.gp",
                JointCoverageScript("../data/babbling_poses.tsv", joints));
    RunGnuplot(plots / "babbling-joints.gp", plots / "babbling-joints", "1100,600", "1100,600",
               &files);
    md += fmt::format("Joint-space coverage:\n\n![joints]({})\n\n",
                      relative(plots / "babbling-joints.png"));
  } else {
    files.warnings.push_back("data/babbling_poses.tsv is missing: no joint coverage plot");
  }
  if (fs::exists(run_dir / "babble.dat")) {
    WriteScript(plots / "babbling-image.gp", ImageCoverageScript("../babble.dat", width, height));
    RunGnuplot(plots / "babbling-image.gp", plots / "babbling-image", "1100,480", "1100,480",
               &files);
    md += fmt::format("Image-space coverage (colour: marker):\n\n![image]({})\n\n",
                      relative(plots / "babbling-image.png"));
  } else {
    files.warnings.push_back("babble.dat is missing: no image coverage plot");
  }

  // Model accuracy.
  if (fs::exists(run_dir / "data" / "model_accuracy.tsv")) {
    md += "## Forward model\n\n";
    WriteScript(plots / "model-accuracy.gp", AccuracyScript("../data/model_accuracy.tsv"));
    RunGnuplot(plots / "model-accuracy.gp", plots / "model-accuracy", "800,450", "800,450", &files);
    md += fmt::format("![accuracy]({})\n\n", relative(plots / "model-accuracy.png"));
    if (fs::exists(run_dir / "data" / "training_curves.tsv")) {
      WriteScript(plots / "training-curves.gp", CurvesScript("../data/training_curves.tsv"));
      RunGnuplot(plots / "training-curves.gp", plots / "training-curves", "900,450", "900,450",
                 &files);
      md += fmt::format("![training]({})\n\n", relative(plots / "training-curves.png"));
    }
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
