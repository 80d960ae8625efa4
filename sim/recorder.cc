#include "sim/recorder.h"

#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.h"

namespace cubreach::sim {

namespace {

using nlohmann::json;

json Vec(const Eigen::Vector3d& v) {
  return json::array({v.x(), v.y(), v.z()});
}
json Vec2(const Eigen::Vector2d& v) {
  return json::array({v.x(), v.y()});
}

json Pose(const Eigen::Isometry3d& X) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) {
    rows.push_back(json::array({X(i, 0), X(i, 1), X(i, 2), X(i, 3)}));
  }
  return rows;
}

json Point(const PointTruth& p) {
  json eyes = json::array();
  for (std::size_t e = 0; e < 2; ++e) {
    eyes.push_back({{"uv", Vec2(p.uv[e])},
                    {"in_front", p.in_front[e]},
                    {"in_image", p.in_image[e]},
                    {"unoccluded", p.unoccluded[e]},
                    {"visible", p.visible(static_cast<hal::Eye>(e))}});
  }
  return {{"p_world", Vec(p.p_World)}, {"eyes", eyes}};
}

}  // namespace

std::string GroundTruthToJson(const GroundTruth& t, std::uint64_t sequence) {
  json j;
  j["sequence"] = sequence;
  j["time_s"] = static_cast<double>(t.time_ns) * 1e-9;
  j["joints"] = {{"torso", t.torso}, {"right_arm", t.right_arm}, {"head", t.head}};
  j["X_world_camera"] = {{"left", Pose(t.X_WorldCamera[0])}, {"right", Pose(t.X_WorldCamera[1])}};
  j["X_world_hand"] = Pose(t.X_WorldHand);
  if (t.ball.present) {
    json ball = Point(t.ball);
    ball["radius"] = t.ball.radius;
    for (std::size_t e = 0; e < 2; ++e) {
      if (!t.ball.outline_valid[e]) continue;
      const kinematics::ImageEllipse& o = t.ball.outline[e];
      ball["eyes"][e]["outline"] = {{"centre", Vec2(o.centre)},
                                    {"semi_major", o.semi_major},
                                    {"semi_minor", o.semi_minor},
                                    {"angle", o.angle}};
    }
    j["ball"] = ball;
  }
  json markers = json::array();
  for (const MarkerTruth& m : t.markers) {
    json mj = Point(m);
    mj["name"] = m.name;
    mj["p_hand"] = Vec(m.p_Hand);
    markers.push_back(mj);
  }
  j["markers"] = markers;
  return j.dump();
}

void WritePngAtomically(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<unsigned char> png;
  if (image.empty() || !cv::imencode(".png", image, png)) {
    throw std::runtime_error(fmt::format("{}: cannot encode the image as PNG", path.string()));
  }
  files::WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

cv::Mat ComposeSnapshot(const Snapshot& s) {
  const int width = s.world.cols;
  const int eye_width = width / 2;
  const int eye_height = s.left.rows * eye_width / std::max(1, s.left.cols);
  cv::Mat out(s.world.rows + 1 + eye_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  s.world.copyTo(out(cv::Rect(0, 0, width, s.world.rows)));
  cv::Mat left, right;
  cv::resize(s.left, left, cv::Size(eye_width, eye_height), 0, 0, cv::INTER_AREA);
  cv::resize(s.right, right, cv::Size(eye_width, eye_height), 0, 0, cv::INTER_AREA);
  left.copyTo(out(cv::Rect(0, s.world.rows + 1, eye_width, eye_height)));
  right.copyTo(out(cv::Rect(width - eye_width, s.world.rows + 1, eye_width, eye_height)));
  return out;
}

Recorder::Recorder(const std::filesystem::path& dir, const Simulation& simulation) : dir_(dir) {
  if (std::filesystem::exists(dir_ / "truth.jsonl")) {
    throw std::runtime_error(fmt::format(
        "{}: already holds a recording (truth.jsonl); choose another folder", dir_.string()));
  }
  std::filesystem::create_directories(dir_ / "frames");
  const hal::CameraIntrinsics k = simulation.scene().eye_intrinsics;
  json meta;
  meta["scenario"] = simulation.scenario().name;
  meta["source"] = simulation.scenario().source;
  meta["seed"] = simulation.scenario().seed;
  meta["rate_hz"] = simulation.scenario().cameras.rate_hz;
  meta["intrinsics"] = {{"width", k.width}, {"height", k.height}, {"fx", k.fx},
                        {"fy", k.fy},       {"cx", k.cx},         {"cy", k.cy}};
  json markers = json::array();
  for (const MarkerConfig& m : simulation.scenario().robot.markers) {
    markers.push_back({{"name", m.name},
                       {"p_hand", m.position},
                       {"radius", m.radius},
                       {"colour", {m.colour.r, m.colour.g, m.colour.b}}});
  }
  meta["markers"] = markers;
  meta["frames"] = "frames/NNNNNN_left.png, frames/NNNNNN_right.png (NNNNNN = sequence)";
  files::WriteFileAtomically(dir_ / "meta.json", meta.dump(2) + "\n");
}

void Recorder::Record(const hal::StereoFrame& frame, const GroundTruth& truth) {
  const std::string stem = fmt::format("{:06d}", frame.sequence);
  WritePngAtomically(dir_ / "frames" / (stem + "_left.png"), frame.left);
  WritePngAtomically(dir_ / "frames" / (stem + "_right.png"), frame.right);
  files::AppendDurably(dir_ / "truth.jsonl", GroundTruthToJson(truth, frame.sequence) + "\n");
  ++frames_;
}

}  // namespace cubreach::sim
