// bench/reach_compare: the reach benchmark's table. Reads the summaries (summary.json) that
// `cubreach demo --targets N` wrote for the same ball positions with different Jacobians, the
// first being the anchor (the oracle: the simulator's exact kinematics), and prints per run the
// success rate, the final image and 3D errors, the steps and simulated time to converge, and the
// steps beside the anchor's on the targets both reached. bench/reach/reach_targets.sh runs it.
//
//   reach_compare oracle=RUN/summary.json learnt=RUN2/summary.json broyden=RUN3/summary.json

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace {

using nlohmann::json;

struct Run {
  std::string label;
  std::string jacobian;
  std::map<int, json> reaches;  // by index: the same index is the same ball in every run
};

Run Load(const std::string& argument) {
  const std::size_t eq = argument.find('=');
  if (eq == std::string::npos)
    throw std::invalid_argument("expected LABEL=SUMMARY.json: " + argument);
  Run run;
  run.label = argument.substr(0, eq);
  const std::string path = argument.substr(eq + 1);
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  const json summary = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (summary.is_discarded() || !summary.contains("reaches"))
    throw std::runtime_error(path + ": not a demo summary (no \"reaches\")");
  run.jacobian = summary.value("servo", json::object()).value("jacobian", "?");
  if (summary.value("model", json::object()).value("kind", "") == "oracle")
    run.jacobian += " (oracle)";
  for (const json& r : summary["reaches"]) run.reaches[r.at("index").get<int>()] = r;
  return run;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(at));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

/// A number of a reach, NaN when absent or null.
double Number(const json& reach, const char* key) {
  const auto it = reach.find(key);
  return it != reach.end() && it->is_number() ? it->get<double>()
                                              : std::numeric_limits<double>::quiet_NaN();
}

std::vector<double> Column(const Run& run, const char* key, bool succeeded_only) {
  std::vector<double> v;
  for (const auto& [index, r] : run.reaches) {
    if (succeeded_only && !r.value("success", false)) continue;
    const double x = Number(r, key);
    if (std::isfinite(x)) v.push_back(x);
  }
  return v;
}

std::string MedianP95(const std::vector<double>& v, const char* format) {
  if (v.empty()) return "–";
  return fmt::format(fmt::runtime(format), Quantile(v, 0.5), Quantile(v, 0.95));
}

// Which arm reached (or tried last): the tile's name says it ("left-…"); none without tiles.
std::string Arm(const json& reach) {
  const std::string tile = reach.value("tile", "");
  if (tile.empty()) return "–";
  return tile.rfind("left-", 0) == 0 ? "left" : "right";
}

// Success by region of the table, seen from above (the robot at the bottom, its left on the
// left): 4 cm cells, each "reached/balls" of `run`, and per arm.
void PrintRegions(const Run& run) {
  constexpr double kCell = 0.04;
  std::map<std::pair<int, int>, std::pair<int, int>> cells;  // (row, column) → reached, balls
  std::map<std::string, std::pair<int, int>> arms;
  int row_min = 1 << 20, row_max = -(1 << 20), col_min = 1 << 20, col_max = -(1 << 20);
  for (const auto& [index, r] : run.reaches) {
    const json p = r.value("p_world_ball", json::array());
    if (p.size() != 3) continue;
    const int row = static_cast<int>(std::floor(p[0].get<double>() / kCell));
    const int col = static_cast<int>(std::floor(-p[1].get<double>() / kCell));  // left first
    const bool ok = r.value("success", false);
    auto& cell = cells[{row, col}];
    cell.first += ok ? 1 : 0;
    ++cell.second;
    auto& arm = arms[Arm(r)];
    arm.first += ok ? 1 : 0;
    ++arm.second;
    row_min = std::min(row_min, row);
    row_max = std::max(row_max, row);
    col_min = std::min(col_min, col);
    col_max = std::max(col_max, col);
  }
  if (cells.empty()) return;
  fmt::print(
      "\nsuccess by region, run '{}' (reached/balls per {:.0f} cm cell; seen from above, "
      "the robot below the last row, its left on the left):\n",
      run.label, 100 * kCell);
  fmt::print("{:>12}", "x \\ y [m]");
  for (int c = col_min; c <= col_max; ++c) fmt::print(" {:>6.2f}", -(c + 0.5) * kCell);
  fmt::print("\n");
  for (int row = row_max; row >= row_min; --row) {
    fmt::print("{:>12.2f}", (row + 0.5) * kCell);
    for (int c = col_min; c <= col_max; ++c) {
      const auto it = cells.find({row, c});
      if (it == cells.end()) {
        fmt::print(" {:>6}", "·");
      } else {
        fmt::print(" {:>6}", fmt::format("{}/{}", it->second.first, it->second.second));
      }
    }
    fmt::print("\n");
  }
  for (const auto& [arm, count] : arms)
    fmt::print("  arm {:<5}: {}/{} reached\n", arm, count.first, count.second);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: reach_compare ANCHOR_LABEL=SUMMARY.json [LABEL=SUMMARY.json …]\n");
    return 2;
  }
  std::vector<Run> runs;
  try {
    for (int i = 1; i < argc; ++i) runs.push_back(Load(argv[i]));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reach_compare: %s\n", e.what());
    return 1;
  }
  const Run& anchor = runs.front();
  fmt::print(
      "reach benchmark: {} ball positions (the demo's ball, then random reachable ones); "
      "anchor '{}'\n\n",
      anchor.reaches.size(), anchor.label);
  fmt::print("{:<10} {:<20} {:>12} {:>17} {:>17} {:>17} {:>17} {:>15} {:>15} {:>17}\n", "run",
             "jacobian", "success", "image px med/p95", "true px med/p95", "hand-pt mm m/p95",
             "hand-ball mm m/p95", "steps med/p95", "sim s med/p95", "steps / anchor's");
  for (const Run& run : runs) {
    int succeeded = 0;
    for (const auto& [index, r] : run.reaches) succeeded += r.value("success", false) ? 1 : 0;
    const auto n = static_cast<int>(run.reaches.size());
    // Steps beside the anchor's, on the balls both reached.
    std::vector<double> ratios;
    for (const auto& [index, r] : run.reaches) {
      const auto a = anchor.reaches.find(index);
      if (a == anchor.reaches.end() || !r.value("success", false) ||
          !a->second.value("success", false))
        continue;
      ratios.push_back(Number(r, "steps") / Number(a->second, "steps"));
    }
    fmt::print(
        "{:<10} {:<20} {:>5}/{:<3} {:>3.0f}% {:>17} {:>17} {:>17} {:>17} {:>15} {:>15} {:>17}\n",
        run.label, run.jacobian, succeeded, n, n > 0 ? 100.0 * succeeded / n : 0.0,
        MedianP95(Column(run, "image_error_px", false), "{:.2f} / {:.2f}"),
        MedianP95(Column(run, "true_image_error_px", false), "{:.2f} / {:.2f}"),
        MedianP95(Column(run, "hand_target_distance_mm", false), "{:.1f} / {:.1f}"),
        MedianP95(Column(run, "hand_ball_distance_mm", false), "{:.1f} / {:.1f}"),
        MedianP95(Column(run, "steps", true), "{:.0f} / {:.0f}"),
        MedianP95(Column(run, "time_s", true), "{:.2f} / {:.2f}"),
        ratios.empty() ? std::string("–")
                       : fmt::format("{:.2f}x ({} both)", Quantile(ratios, 0.5), ratios.size()));
  }
  fmt::print(
      "\ngoals: success ≥ 99 %, final image error < 1 px, steps within 1.2x of the "
      "oracle's (medians; image errors and distances over every reach, steps and time over "
      "the successful ones)\n");
  fmt::print("failures:\n");
  for (const Run& run : runs) {
    for (const auto& [index, r] : run.reaches) {
      if (r.value("success", false)) continue;
      const json p = r.value("p_world_ball", json::array());
      fmt::print(
          "  {:<10} reach {:>3}: {} / {}, image {:.2f} px, hand {:.1f} mm from its point, "
          "ball at {}, tile {}\n",
          run.label, index, r.value("outcome", "?"), r.value("servo", "?"),
          Number(r, "image_error_px"), Number(r, "hand_target_distance_mm"), p.dump(),
          r.value("tile", "–"));
    }
  }
  for (const Run& run : runs) PrintRegions(run);
  return 0;
}
