// `cubreach demo`: the main job. On the simulator, in one process: learn the colours, babble,
// train the forward model, find and triangulate the ball, reach it, and write a report.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "apps/common/demo_config.h"
#include "apps/common/reach_session.h"
#include "apps/common/report.h"
#include "apps/common/workspace_tiles.h"
#include "apps/cubreach/verbs.h"
#include "control/anfis/model_file.h"
#include "control/babbling/babbler.h"
#include "control/dataset.h"
#include "control/forward_model.h"
#include "control/gaze/hand_gaze.h"
#include "core/atomic_file.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "vision/pipeline.h"

namespace cubreach::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

struct DemoOptions {
  std::string config;
  bool quick{false};
  int targets{0};  // 0 = the config's
  bool json{false};
  std::string out;
  std::string model;  // reuse a trained model file or run folder: no babbling, no training
  int tiles{0};       // 0 = the config's
  bool oracle{false};
  std::string jacobian;
  std::uint64_t seed{0};
  std::string arm;           // "left" or "right": that arm only; empty: the config's arms
  bool colours_only{false};  // learn the colours into OUT/colors.yaml, then stop
};

// Progress on stderr (stdout is the --json summary's).
class Progress {
 public:
  Progress() : start_(std::chrono::steady_clock::now()) {}
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  template <typename... Args>
  void Say(fmt::format_string<Args...> format, Args&&... args) {
    fmt::print(stderr, "[{:6.1f} s] {}\n", elapsed(),
               fmt::format(format, std::forward<Args>(args)...));
    std::fflush(stderr);
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

std::string DefaultOutDir() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buffer[64];
  std::strftime(buffer, sizeof buffer, "runs/demo-%Y%m%d-%H%M%S", &tm);
  return buffer;
}

std::array<double, 7> Rad(const std::array<double, 7>& deg) {
  std::array<double, 7> r{};
  for (std::size_t i = 0; i < 7; ++i) r[i] = deg[i] * kDegToRad;
  return r;
}

json Vec(const std::array<double, 3>& v) {
  return json::array({v[0], v[1], v[2]});
}

// The dataset header for the scenario's robot babbling `side`'s arm at the fixed head pose (the
// reference view, when the head moves).
control::DatasetHeader MakeHeader(const sim::Scenario& scenario, const sim::SimRobot& robot,
                                  kinematics::Side side, double wrist_yaw, bool head_moves) {
  control::DatasetHeader h;
  h.SetHeadMoves(head_moves);
  h.robot = scenario.name;
  const hal::JointGroup* arm = robot.joint_group(demo::ArmGroup(side));
  const auto names = arm->joint_names();
  for (int j = 0; j < control::kNumModelJoints; ++j)
    h.joint_names.push_back(names[static_cast<std::size_t>(j)]);
  h.held_joint.name = names[6];
  h.held_joint.position_rad = wrist_yaw;
  for (int j = 0; j < 6; ++j)
    h.head_rad[static_cast<std::size_t>(j)] =
        scenario.robot.head_deg[static_cast<std::size_t>(j)] * kDegToRad;
  for (int j = 0; j < 3; ++j)
    h.torso_rad[static_cast<std::size_t>(j)] =
        scenario.robot.torso_deg[static_cast<std::size_t>(j)] * kDegToRad;
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  h.cameras = {control::DatasetCamera::FromIntrinsics(k),
               control::DatasetCamera::FromIntrinsics(k)};
  const auto positions = demo::HandMarkerPositions(scenario, side);
  for (std::size_t m = 0; m < positions.size(); ++m)
    h.markers.push_back({scenario.robot.markers[m].name, positions[m]});
  return h;
}

// Babbles through the controller's babble mode into the dataset file (resuming it).
json Babble(demo::LockStepRig& rig, control::Babbler& babbler, control::DatasetWriter& writer,
            int wanted_poses, Progress& progress) {
  json out;
  // A session is poses of the sequence, not captures: a pose skipped (out of view, refused by
  // the workspace guard) or not captured counts as babbled, and resuming goes on after the last
  // pose in the file.
  const std::int64_t start = writer.next_pose();
  const int remaining = static_cast<int>(std::max<std::int64_t>(0, wanted_poses - start));
  out["resumed_poses"] = writer.dataset().num_poses();
  if (remaining == 0) {
    progress.Say("babbling: {} poses already babbled into {} ({} captured)", start,
                 writer.path().string(), writer.dataset().num_poses());
  } else {
    rig.controller().AttachBabbler(&babbler, remaining);
    control::ModeRequest request;
    request.mode = control::Mode::kBabble;
    request.babble_first_index = start;
    std::vector<control::Capture> batch;
    double next_report = 0.0;
    const double sim_start = rig.now_s();
    auto drain = [&] {
      control::Capture c;
      while (babbler.TryPopCapture(&c)) batch.push_back(c);
      if (batch.size() >= 32) {
        writer.Append(batch);
        batch.clear();
      }
      if (progress.elapsed() >= next_report) {
        next_report = progress.elapsed() + 5.0;
        progress.Say("babbling: {:5.1f} % ({} poses visited, {} captured, {:.0f} s simulated)",
                     100.0 * babbler.progress(), babbler.stats().poses_visited,
                     babbler.stats().captures, rig.now_s() - sim_start);
      }
    };
    const double timeout =
        remaining * (babbler.config().move_timeout_s + babbler.config().settle_s +
                     babbler.config().capture_timeout_s + 0.5);
    rig.Request(request, timeout, drain);
    drain();
    control::Capture c;
    while (babbler.TryPopCapture(&c)) batch.push_back(c);
    writer.Append(batch);
    rig.controller().AttachBabbler(nullptr, 0);
    const control::BabblerStats s = babbler.stats();
    out["visited"] = s.poses_visited;
    out["captures"] = s.captures;
    out["skipped_empty"] = s.empty;
    out["skipped_unsafe"] = s.skipped_unsafe;
    out["unreached"] = s.unreached;
    out["timeouts"] = s.timeouts;
    out["contacts"] = s.contacts;
    if (s.contacts > 0) {
      const auto names = rig.robot()
                             .joint_group(demo::ArmGroup(rig.controller().config().arm_side))
                             ->joint_names();
      const std::string joint = s.last_contact_joint >= 0
                                    ? names[static_cast<std::size_t>(s.last_contact_joint)]
                                    : std::string("?");
      out["last_contact"] = {{"joint", joint}, {"error_deg", s.last_contact_error_deg}};
      progress.Say(
          "babbling: {} moves stopped by a contact and backed off (the last: {} {:.1f}° "
          "behind its set-point)",
          s.contacts, joint, s.last_contact_error_deg);
    }
    out["sim_time_s"] = rig.now_s() - sim_start;
  }
  return out;
}

void WriteBabblingData(const fs::path& run_dir, const control::BabblingDataset& data) {
  std::vector<std::vector<double>> rows;
  std::set<std::int64_t> seen;
  for (const auto& o : data.observations()) {
    if (!seen.insert(o.pose).second) continue;
    std::vector<double> row{static_cast<double>(o.pose)};
    for (int j = 0; j < control::kNumModelJoints; ++j) row.push_back(o.q(j));
    rows.push_back(std::move(row));
  }
  report::WriteTable(run_dir / "data" / "babbling_poses.tsv",
                     {"pose", "q0", "q1", "q2", "q3", "q4", "q5"}, rows);
}

json ModelReport(const fs::path& run_dir, const control::ForwardModelBundle& bundle) {
  json m;
  m["kind"] = "anfis-forward-model";
  m["poses"] = bundle.report.poses;
  m["observations"] = bundle.report.observations;
  m["training_s"] = bundle.report.seconds;
  m["worst_check_rmse_px"] = bundle.report.worst_check_rmse_px();
  std::vector<std::vector<double>> rows;
  std::size_t epochs = 0;
  const char* short_names[] = {"u_L", "v_L", "u_R", "v_R"};
  for (std::size_t o = 0; o < bundle.report.outputs.size(); ++o) {
    const auto& r = bundle.report.outputs[o];
    m["outputs"].push_back({{"name", r.name},
                            {"rules", r.rules},
                            {"train_rmse_px", r.train_rmse_px},
                            {"check_rmse_px", r.check_rmse_px},
                            {"check_max_px", r.check_max_error_px},
                            {"epochs", r.epochs_run}});
    rows.push_back({static_cast<double>(o), static_cast<double>(r.rules), r.train_rmse_px,
                    r.check_rmse_px, r.check_max_error_px});
    epochs = std::max({epochs, r.train_curve.size(), r.check_curve.size()});
  }
  // model_accuracy.tsv: name in column 1 for gnuplot's xtic: written by hand.
  std::string text = "# output index rules train_rmse_px check_rmse_px check_max_px\n";
  for (std::size_t o = 0; o < rows.size(); ++o) {
    text += fmt::format("{}\t{}\t{:.6g}\t{:.6g}\t{:.6g}\n", short_names[o],
                        static_cast<int>(rows[o][1]), rows[o][2], rows[o][3], rows[o][4]);
  }
  // Columns: output, rules, train, check, max → gnuplot uses 3:xtic(1), 4, 5 — keep rules in 2.
  fs::create_directories(run_dir / "data");
  files::WriteFileAtomically(run_dir / "data" / "model_accuracy.tsv", text);
  std::vector<std::vector<double>> curves;
  for (std::size_t e = 0; e < epochs; ++e) {
    std::vector<double> row{static_cast<double>(e + 1)};
    for (const auto& r : bundle.report.outputs) {
      row.push_back(e < r.train_curve.size() ? r.train_curve[e] : std::nan(""));
      row.push_back(e < r.check_curve.size() ? r.check_curve[e] : std::nan(""));
    }
    curves.push_back(std::move(row));
  }
  if (!curves.empty()) {
    report::WriteTable(run_dir / "data" / "training_curves.tsv",
                       {"epoch", "uL_train", "uL_check", "vL_train", "vL_check", "uR_train",
                        "uR_check", "vR_train", "vR_check"},
                       curves);
  }
  return m;
}

json ReachJson(const demo::ReachResult& r, const json& pictures) {
  json j;
  j["index"] = r.index;
  j["success"] = r.success;
  j["outcome"] = control::ToString(r.outcome);
  j["servo"] = control::ToString(r.servo);
  j["tracked"] = r.tracked;
  j["track_time_s"] = r.track_time_s;
  j["p_world_ball"] = Vec(r.p_WorldBall);
  j["p_world_ball_estimate"] = Vec(r.p_WorldBallEstimate);
  j["triangulation_error_mm"] = 1000.0 * r.triangulation_error_m;
  j["image_error_px"] = r.image_error_px;
  j["true_image_error_px"] =
      std::isfinite(r.true_image_error_px) ? json(r.true_image_error_px) : json(nullptr);
  j["hand_target_distance_mm"] = std::isfinite(r.hand_target_distance_m)
                                     ? json(1000.0 * r.hand_target_distance_m)
                                     : json(nullptr);
  j["hand_ball_distance_mm"] = 1000.0 * r.hand_ball_distance_m;
  j["ball_displacement_mm"] = 1000.0 * r.ball_displacement_m;
  j["head_deg"] = r.head_deg;
  j["head_from_fixed_deg"] = r.head_from_fixed_deg;
  j["steps"] = r.steps;
  j["attempts"] = r.attempts;
  j["time_s"] = r.time_s;
  if (r.prediction) {
    j["prediction"] = {{"status", control::ToString(r.prediction->status)},
                       {"reachable", r.prediction->reachable},
                       {"error_px", r.prediction->error_px},
                       {"motion_rad", r.prediction->motion_rad},
                       {"time_s", r.prediction->time_s}};
  }
  if (!r.refused.empty()) j["refused"] = r.refused;
  if (!pictures.is_null()) j["pictures"] = pictures;
  return j;
}

// A tile's model and what it was learnt from.
struct TileModel {
  std::unique_ptr<control::FeatureModel> model;
  std::unique_ptr<control::ForwardModelAdapter> adapter;
  std::optional<control::BabblingDataset> dataset;
};

// Babbles tile `tile` with its rig into DIR/babble.dat (resuming it) and trains its model into
// DIR/model.json. The ball is aside meanwhile. `out` gets the tile's babbling and model figures.
TileModel LearnTile(demo::LockStepRig& rig, const demo::WorkspaceTile& tile,
                    const demo::StageSizes& sizes, const sim::Scenario& scenario,
                    const fs::path& dir, Progress& progress, json* out, json* timing) {
  sim::Simulation& simulation = rig.simulation();
  sim::SimRobot& robot = rig.robot();
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  fs::create_directories(dir);
  double t = progress.elapsed();
  control::BabblingConfig babbling = tile.babbling;
  babbling.num_poses = sizes.babble_poses;
  const auto limits = robot.joint_group(demo::ArmGroup(tile.arm))->limits();
  // With gaze_follows_hand, the head looks at the markers' centroid at each pose.
  const control::KinematicHandGaze hand_gaze(
      simulation.kinematics(), tile.arm, rig.controller().torso_angles(),
      demo::HandMarkerCentroid(scenario, tile.arm), rig.controller().gaze());
  control::Babbler babbler(babbling, limits, nullptr, {k, k}, &hand_gaze,
                           &rig.controller().workspace_guard());
  control::DatasetHeader header = MakeHeader(
      scenario, robot, tile.arm, babbling.wrist_yaw_deg * kDegToRad, babbling.head_moves());
  // The tile's model is babbled and used at its own head.
  for (std::size_t j = 0; j < 6; ++j)
    header.head_rad[j] = rig.controller().fixed_head()(static_cast<int>(j));
  control::DatasetWriter writer(dir / "babble.dat", header);
  // The base tile speaks as the one-box demo always has ("babbling: …").
  const std::string label = tile.name == "base" ? std::string() : " " + tile.name;
  progress.Say("babbling{}: {} poses in the box [{}] … [{}] deg", label, sizes.babble_poses,
               fmt::join(babbling.box_min_deg, ", "), fmt::join(babbling.box_max_deg, ", "));
  (*out)["name"] = tile.name;
  (*out)["arm"] = kinematics::ToString(tile.arm);
  (*out)["shift_deg"] = tile.shift_deg;
  (*out)["head_deg"] = tile.controller.fixed_head_deg;
  (*out)["babbling"] = Babble(rig, babbler, writer, sizes.babble_poses, progress);
  TileModel m;
  m.dataset = writer.dataset();
  const double babbling_s = progress.elapsed() - t;
  const control::CoverageSummary coverage = control::SummarizeCoverage(
      *m.dataset, std::vector<double>(babbler.box_min().data(), babbler.box_min().data() + 6),
      std::vector<double>(babbler.box_max().data(), babbler.box_max().data() + 6));
  json& b = (*out)["babbling"];
  b["poses"] = coverage.poses;
  b["observations"] = coverage.observations;
  b["box_cell_fraction"] = coverage.box_cell_fraction;
  b["image_cell_fraction"] = {coverage.eyes[0].cell_fraction, coverage.eyes[1].cell_fraction};
  b["coverage_text"] = coverage.ToText();
  b["wall_s"] = babbling_s;
  WriteBabblingData(dir, *m.dataset);
  progress.Say("babbling{}: {} poses, {} observations in {}", label, coverage.poses,
               coverage.observations, (dir / "babble.dat").string());

  t = progress.elapsed();
  control::TrainForwardOptions train = demo::TrainOptionsFrom(sizes.training);
  train.eye_kinematics = &simulation.kinematics();  // for a dataset babbled with the head moving
  double next = 0.0;
  train.on_progress = [&](const control::TrainProgress& p) {
    if (progress.elapsed() < next && p.stage != control::TrainProgress::Stage::kDone) return;
    next = progress.elapsed() + 5.0;
    progress.Say("training{}: {}", label, p.Describe());
  };
  control::ForwardModelBundle bundle = control::TrainForwardModel(*m.dataset, train);
  control::SaveForwardModel(dir / "model.json", bundle);
  (*out)["model"] = ModelReport(dir, bundle);
  (*out)["model"]["wall_s"] = progress.elapsed() - t;
  (*timing)["babbling_s"] = timing->value("babbling_s", 0.0) + babbling_s;
  (*timing)["training_s"] = timing->value("training_s", 0.0) + (progress.elapsed() - t);
  progress.Say("training{}: done, worst held-out RMSE {:.2f} px → {}", label,
               bundle.report.worst_check_rmse_px(), (dir / "model.json").string());
  auto forward = std::make_unique<control::ForwardModel>(std::move(bundle));
  forward->EnableHeadTransfer(simulation.kinematics());  // controller.reach_head: current
  m.adapter = std::make_unique<control::ForwardModelAdapter>(
      forward.get(), control::AdaptationOptions{}, &*m.dataset);
  m.model = std::move(forward);
  return m;
}

struct TiledReach {
  demo::ReachResult result;
  int tile{-1};                          // the tile that reached (or tried last), -1 none
  std::vector<std::string> tiles_tried;  // in order
};

// The result for a ball no tile's model reaches: refused before the arm moves, with every tile's
// reason, measured against the truth as RunReach measures its own refusals.
demo::ReachResult Refused(demo::LockStepRig& rig, const demo::BallTrack& track,
                          const demo::TileChoice& choice, int index, bool pictures) {
  demo::ReachResult r;
  r.index = index;
  const sim::GroundTruth truth = rig.simulation().Truth();
  const kinematics::IcubKinematics& kin = rig.simulation().kinematics();
  r.p_WorldBall = {truth.ball.p_World.x(), truth.ball.p_World.y(), truth.ball.p_World.z()};
  const Eigen::Vector3d estimate = kin.X_WorldRoot() * track.p_RootBall;
  r.p_WorldBallEstimate = {estimate.x(), estimate.y(), estimate.z()};
  r.triangulation_error_m = (estimate - truth.ball.p_World).norm();
  r.tracked = track.tracked;
  r.track_time_s = track.time_s;
  r.outcome = control::Outcome::kServoFailed;
  r.refused = "unreachable by every tile's model: " + choice.refused;
  r.steps = 0;
  r.time_s = 0.0;
  r.hand_ball_distance_m =
      (truth.hand_markers(rig.controller().config().arm_side)[0].p_World - truth.ball.p_World)
          .norm();
  r.hand_target_distance_m = std::nan("");
  r.true_image_error_px = std::nan("");
  if (choice.predictions.front()) {
    r.prediction = choice.predictions.front();
    r.servo = r.prediction->status;
    r.image_error_px = r.prediction->error_px;
  }
  if (pictures) {
    r.start =
        demo::TakePictures(rig.simulation(), rig.last_frame(), rig.last_detections(), nullptr);
    r.end = r.start;
  }
  return r;
}

// One tile: demo::RunReach. Tiles: the ball is looked for from each arm's base head in turn
// (demo::TrackFromEachArm), the tiles whose models reach it are ranked (demo::ChooseTile), and
// the best one's rig reaches the tracked ball from the tile's servo start (the next one's, the
// ball looked for again, when it stops short); a ball no tile's model reaches is refused with
// every tile's reason.
TiledReach ReachWithTiles(const std::vector<demo::LockStepRig*>& rigs,
                          const std::vector<demo::WorkspaceTile>& tiles,
                          const std::array<double, 7>& home, demo::ReachOptions options,
                          int index) {
  TiledReach out;
  if (tiles.size() == 1) {
    out.tile = 0;
    out.result = demo::RunReach(*rigs.front(), home, options, index);
    return out;
  }
  auto [looker, track] = demo::TrackFromEachArm(rigs, tiles, home, options);
  demo::LockStepRig& first = *rigs[static_cast<std::size_t>(looker)];
  if (!track.known) {
    // RunReach's own answer for a ball the eyes do not find.
    out.result = demo::RunReach(first, home, options, index);
    return out;
  }
  // The best tile first. When its reach stops short — the servo stalled, the workspace guard or
  // a contact stopped it (the controller's own outcome, not the truth) — the ball is looked at
  // again (a touch may have moved it) and the best tile not yet tried goes next.
  int attempts = 0;
  std::int64_t steps = 0;
  double time_s = 0.0;
  double track_time_s = 0.0;
  while (out.tiles_tried.size() < tiles.size()) {
    track_time_s += track.time_s;
    const demo::TileChoice choice =
        demo::ChooseTile(rigs, tiles, track.p_RootBall, options.prediction);
    int next = -1;
    for (const int t : choice.ranked) {
      const std::string& name = tiles[static_cast<std::size_t>(t)].name;
      if (std::find(out.tiles_tried.begin(), out.tiles_tried.end(), name) ==
          out.tiles_tried.end()) {
        next = t;
        break;
      }
    }
    if (next < 0 && out.tiles_tried.empty()) {
      out.result = Refused(first, track, choice, index, options.pictures);
      return out;
    }
    if (next < 0) break;
    const demo::WorkspaceTile& tile = tiles[static_cast<std::size_t>(next)];
    if (options.servo_start) options.servo_start = tile.servo_start;
    out.tile = next;
    out.result = demo::RunReach(*rigs[static_cast<std::size_t>(next)], home, options, index,
                                &track.p_RootBall);
    attempts += out.result.attempts;
    steps += std::max<std::int64_t>(0, out.result.steps);
    time_s += std::max(0.0, out.result.time_s);
    out.tiles_tried.push_back(tile.name);
    const control::Outcome o = out.result.outcome;
    const bool stalled = o == control::Outcome::kServoFailed &&
                         (out.result.servo == control::ServoStatus::kOutOfReach ||
                          out.result.servo == control::ServoStatus::kNoProgress);
    if (!stalled && o != control::Outcome::kGuarded && o != control::Outcome::kContact) break;
    // Only a ball centred again counts: the gaze keeps its last estimate of a ball it has lost
    // (knocked off the table, it is not where it was).
    std::tie(looker, track) = demo::TrackFromEachArm(rigs, tiles, home, options);
    if (!track.tracked) break;
  }
  out.result.attempts = attempts;
  out.result.steps = steps;
  out.result.time_s = time_s;
  out.result.tracked = track.tracked;
  out.result.track_time_s = track_time_s;
  out.result.triangulation_spread_m = track.spread_m;
  return out;
}

// One lock-step rig (controller) per tile on one simulated robot.
struct TileRigs {
  TileRigs(sim::SimRobot* robot, vision::Pipeline* pipeline,
           const std::vector<demo::WorkspaceTile>& tiles, const demo::RigOptions& options) {
    for (const auto& tile : tiles) {
      owned.push_back(
          std::make_unique<demo::LockStepRig>(robot, pipeline, tile.controller, options));
      rigs.push_back(owned.back().get());
    }
  }
  std::vector<std::unique_ptr<demo::LockStepRig>> owned;
  std::vector<demo::LockStepRig*> rigs;  // rigs[t]: tile t's
};

// A simulation of its own where an arm learns its tiles, beside the demo's: the same scenario
// and colours, every arm held where it starts (a disabled arm falls), a rig per tile.
struct LearningSimulation {
  LearningSimulation(const sim::Scenario& scenario, const sim::SimulationOptions& options,
                     const vision::ColorDatabase& colours,
                     const std::vector<demo::WorkspaceTile>& tiles,
                     const demo::RigOptions& rig_options)
      : simulation(std::make_shared<sim::Simulation>(scenario, options)),
        robot(sim::MakeSimRobot(simulation)),
        pipeline(colours, demo::DemoPipelineConfig(scenario)),
        rigs(robot.get(), &pipeline, tiles, rig_options) {
    demo::HoldArm(*robot, kinematics::Side::kRight);
    if (scenario.robot.left_arm) demo::HoldArm(*robot, kinematics::Side::kLeft);
  }

  std::shared_ptr<sim::Simulation> simulation;
  std::unique_ptr<sim::SimRobot> robot;
  vision::Pipeline pipeline;
  TileRigs rigs;
};

int RunDemo(const DemoOptions& opt) {
  Progress progress;
  json summary;
  summary["format"] = "cubreach-demo-run";
  summary["version"] = 1;
  summary["created_utc"] = anfis::UtcNowIso8601();
  summary["quick"] = opt.quick;

  // --- configuration
  demo::DemoConfig cfg;
  fs::path config_file;
  if (!opt.config.empty()) {
    config_file = opt.config;
  } else if (fs::exists("config/demo.yaml")) {
    config_file = "config/demo.yaml";
  }
  if (!config_file.empty()) cfg = config::LoadFile<demo::DemoConfig>(config_file);
  if (opt.targets > 0) {
    cfg.targets = opt.targets;
  } else if (opt.quick) {
    cfg.targets = 1;
  }
  if (opt.seed != 0) cfg.seed = opt.seed;
  if (!opt.jacobian.empty()) {
    cfg.controller.jacobian =
        config::LoadString<control::JacobianSource>(opt.jacobian, "--jacobian");
  }
  const demo::StageSizes& sizes = opt.quick ? cfg.quick : cfg.full;
  sim::Scenario scenario = cfg.scenario.empty() ? sim::Scenario{} : sim::LoadScenario(cfg.scenario);
  // The workspace as tiles, each its own box, head and model (apps/common/workspace_tiles.h);
  // --quick and a given model file: the first tile only.
  int tile_count = opt.tiles > 0 ? opt.tiles : -1;
  if (!opt.arm.empty()) {
    cfg.arms = {opt.arm == "left" ? kinematics::Side::kLeft : kinematics::Side::kRight};
  }
  if (opt.quick || (!opt.model.empty() && !fs::is_directory(opt.model))) {
    tile_count = 1;
    cfg.arms.resize(1);
  }
  // The left arm is simulated when it learns (it carries the right hand's markers mirrored),
  // starting as the right arm's mirror image: the simulator's default hangs its hand below the
  // table's edge, where the move home would lift it into the table.
  if (!scenario.robot.left_arm &&
      std::find(cfg.arms.begin(), cfg.arms.end(), kinematics::Side::kLeft) != cfg.arms.end()) {
    scenario.robot.left_arm = true;
    scenario.robot.left_arm_deg = scenario.robot.right_arm_deg;
  }
  const std::vector<demo::WorkspaceTile> tiles =
      demo::MakeWorkspaceTiles(cfg, scenario, tile_count, config_file);
  // The arms the tiles are of, in the tiles' order. With one arm nothing else is in the eyes'
  // way: its runs move as they always have.
  std::vector<kinematics::Side> arms;
  for (const std::size_t first : demo::FirstTileOfEachArm(tiles)) arms.push_back(tiles[first].arm);
  const bool both_arms = arms.size() > 1;
  const control::BabblingConfig& babbling = tiles.front().babbling;
  cfg.controller = tiles.front().controller;
  std::array<double, 7> home = Rad(cfg.home_deg);
  home[6] = babbling.wrist_yaw_deg * kDegToRad;

  const fs::path run_dir = opt.out.empty() ? fs::path(DefaultOutDir()) : fs::path(opt.out);
  fs::create_directories(run_dir);
  progress.Say("cubreach demo{} → {}", opt.quick ? " --quick" : "", run_dir.string());
  summary["scenario"] = {{"name", scenario.name}, {"source", scenario.source}};
  if (scenario.table.enabled) {
    summary["table"] = {{"top_centre", scenario.table.top_centre},
                        {"top_size", scenario.table.top_size}};
  }
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  summary["cameras"] = {{"width", k.width}, {"height", k.height}, {"fx", k.fx},
                        {"fy", k.fy},       {"cx", k.cx},         {"cy", k.cy}};
  summary["markers"] = json::array();
  for (const auto& m : scenario.robot.markers) summary["markers"].push_back(m.name);
  summary["servo"] = {{"converged_px", cfg.controller.servo.converged_px},
                      {"jacobian", control::ToString(cfg.controller.jacobian)}};
  json timing;

  // --- the simulator
  sim::SimulationOptions sim_options;
  sim_options.render = true;
  auto simulation = std::make_shared<sim::Simulation>(scenario, sim_options);
  auto robot = sim::MakeSimRobot(simulation);
  // The left arm holds its posture (the right's is moved for colour learning next).
  if (scenario.robot.left_arm) demo::HoldArm(*robot, kinematics::Side::kLeft);

  // --- colours
  double t = progress.elapsed();
  std::vector<std::array<double, 7>> postures;
  for (const auto& p : cfg.colour_postures_deg) postures.push_back(Rad(p));
  demo::ColourLearningResult colours = demo::LearnColours(*robot, postures, cfg.colour_mask_shrink);
  colours.database.Save(run_dir / "colors.yaml");
  report::WritePng(run_dir / "pictures" / "colour-masks.png", colours.sample);
  summary["colours"]["views"] = colours.views;
  const auto colour_names = demo::ObjectColourNames(scenario);
  for (std::size_t i = 0; i < colour_names.size(); ++i) {
    summary["colours"]["objects"].push_back(
        {{"name", colour_names[i]}, {"pixels", colours.pixels[i]}});
  }
  timing["colours_s"] = progress.elapsed() - t;
  progress.Say("colours: learnt {} colours from {} rendered stereo views → colors.yaml",
               colour_names.size(), colours.views);
  if (opt.colours_only) {
    // For cubreachd on the simulator (config/icub-sim.yaml): its colour database.
    fmt::print("{}\n", (run_dir / "colors.yaml").string());
    return 0;
  }
  vision::Pipeline pipeline(colours.database, demo::DemoPipelineConfig(scenario));

  // --- the controller on the simulator, vision in the loop
  demo::RigOptions rig_options;
  rig_options.control_period_s = cfg.control_period_s;
  rig_options.vision_latency_s = cfg.vision_latency_s;
  rig_options.search_windows = cfg.search_windows;
  // One rig (controller) per tile on the one simulated robot; only one steps at a time.
  TileRigs main_rigs(robot.get(), &pipeline, tiles, rig_options);
  const std::vector<demo::LockStepRig*>& rig_list = main_rigs.rigs;
  demo::LockStepRig& rig = *rig_list.front();
  summary["joint_names"] = json::array();
  for (const auto& n : robot->joint_group(demo::ArmGroup(tiles.front().arm))->joint_names())
    summary["joint_names"].push_back(n);

  // --- the models: learnt (babble + train), loaded, or the oracle; one per tile
  std::vector<TileModel> models(tiles.size());
  if (opt.oracle) {
    for (std::size_t i = 0; i < tiles.size(); ++i) {
      std::array<double, 6> head{};
      for (std::size_t j = 0; j < 6; ++j)
        head[j] = tiles[i].controller.fixed_head_deg[j] * kDegToRad;
      models[i].model = std::make_unique<control::OracleModel>(
          simulation->kinematics(),
          demo::OracleConfig(scenario, head, tiles[i].controller.fixed_wrist_yaw_deg * kDegToRad,
                             tiles[i].arm));
    }
    summary["model"] = {{"kind", "oracle"}};
    progress.Say("model: the oracle (exact kinematics) — a diagnostic run, nothing is learnt");
  } else if (!opt.model.empty()) {
    // A model file is one tile's (the first); a run folder holds every tile's.
    for (std::size_t i = 0; i < tiles.size(); ++i) {
      const fs::path file = !fs::is_directory(opt.model) ? fs::path(opt.model)
                            : i == 0                     ? fs::path(opt.model) / "model.json"
                                     : fs::path(opt.model) / "tiles" / tiles[i].name / "model.json";
      auto forward = control::ForwardModel::Load(file);
      forward->EnableHeadTransfer(simulation->kinematics());  // controller.reach_head: current
      if (i == 0) {
        summary["model"] = ModelReport(run_dir, forward->bundle());
        summary["model"]["source"] = file.string();
      }
      progress.Say("model: loaded {}", file.string());
      // The run that trained it left its babbling data beside it: adapt online as that run did.
      const fs::path babble = file.parent_path() / "babble.dat";
      if (fs::exists(babble)) {
        models[i].dataset = control::LoadBabblingDataset(babble);
        // A model file does not say which arm learnt it; the babbling data beside it does.
        const auto arm_joints = robot->joint_group(demo::ArmGroup(tiles[i].arm))->joint_names();
        const auto& learnt = models[i].dataset->header().joint_names;
        if (!learnt.empty() && learnt.front() != arm_joints.front()) {
          throw std::runtime_error(fmt::format(
              "{}: learnt with {} …, not {}'s {} … (--arm, or the config's arms, differ from "
              "the run that learnt it)",
              file.string(), learnt.front(), tiles[i].name, arm_joints.front()));
        }
        models[i].adapter = std::make_unique<control::ForwardModelAdapter>(
            forward.get(), control::AdaptationOptions{}, &*models[i].dataset);
        progress.Say("model: online adaptation primed with {}", babble.string());
      }
      models[i].model = std::move(forward);
    }
  } else {
    // The first arm learns on this simulation; each other arm on a simulation of its own, on a
    // thread of its own (the arms' learning shares nothing but the colours: the machine's second
    // core learns the left arm while the first learns the right).
    std::vector<json> tile_summaries(tiles.size());
    std::vector<json> arm_timing(arms.size(), json::object());
    std::vector<std::exception_ptr> errors(arms.size());
    const double learning_start = progress.elapsed();
    auto learn_arm = [&](std::size_t a, const std::vector<demo::LockStepRig*>& arm_rigs) {
      // The arm explores boxes that reach over the ball: as on the robot, the workspace is
      // cleared while it babbles, and the ball put back afterwards on the demo's simulation (the
      // others are done with once learnt).
      const bool reaches_here = a == 0;
      sim::World& world = arm_rigs.front()->simulation().world();
      const Eigen::Vector3d ball_home = world.BallPosition();
      const bool ball_parked = demo::PutBallAside(world);
      for (std::size_t i = 0; i < tiles.size(); ++i) {
        if (tiles[i].arm != arms[a]) continue;
        // The first tile's files stay at the top of the run folder, where the report reads them.
        const fs::path dir = i == 0 ? run_dir : run_dir / "tiles" / tiles[i].name;
        const demo::StageSizes& tile_sizes = i == 0 ? sizes : cfg.tile_sizes;
        if (both_arms)
          demo::AllArmsHome(arm_rigs, tiles, home, demo::ReachOptions{}.home_timeout_s);
        models[i] = LearnTile(*arm_rigs[i], tiles[i], tile_sizes, scenario, dir, progress,
                              &tile_summaries[i], &arm_timing[a]);
      }
      if (!reaches_here) return;
      // The last pose may hold the hand where the ball was: the arm goes home first (PlaceBall),
      // and the other arm too.
      if (both_arms) demo::AllArmsHome(arm_rigs, tiles, home, demo::ReachOptions{}.home_timeout_s);
      if (ball_parked && !demo::PlaceBall(*arm_rigs.front(), home,
                                          demo::ReachOptions{}.home_timeout_s, ball_home)) {
        throw std::runtime_error("the ball cannot be put back where it was before babbling");
      }
    };
    std::vector<std::thread> workers;
    for (std::size_t a = 1; a < arms.size(); ++a) {
      workers.emplace_back([&, a] {
        try {
          LearningSimulation other(scenario, sim_options, colours.database, tiles, rig_options);
          learn_arm(a, other.rigs.rigs);
        } catch (...) {
          errors[a] = std::current_exception();
        }
      });
    }
    try {
      learn_arm(0, rig_list);
    } catch (...) {
      errors[0] = std::current_exception();
    }
    for (std::thread& w : workers) w.join();
    for (const std::exception_ptr& e : errors)
      if (e) std::rethrow_exception(e);
    summary["tiles"] = tile_summaries;
    summary["babbling"] = tile_summaries.front()["babbling"];
    summary["model"] = tile_summaries.front()["model"];
    // Each stage's time summed over the tiles, and the learning's wall time (arms in parallel).
    for (const json& stages : arm_timing)
      for (const auto& [stage, seconds] : stages.items())
        timing[stage] = timing.value(stage, 0.0) + seconds.get<double>();
    timing["learning_s"] = progress.elapsed() - learning_start;
  }
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    rig_list[i]->controller().SetModel(models[i].model.get());
    if (models[i].adapter) rig_list[i]->AttachAdapter(models[i].adapter.get());
  }

  // --- reaches
  t = progress.elapsed();
  demo::ReachOptions reach_options;
  reach_options.track_timeout_s = cfg.track_timeout_s;
  reach_options.reach_timeout_s = cfg.reach_timeout_s;
  reach_options.success_distance_m = cfg.success_distance_m;
  reach_options.attempts = cfg.reach_attempts;
  std::vector<std::pair<control::ControllerConfig, demo::ReachableOptions>> reachable;
  for (const auto& tile : tiles) {
    demo::ReachableOptions r;
    r.pinned_deg = cfg.reachable_pinned_deg;
    r.servo_start = cfg.servo_from_box_centre ? tile.servo_start : home;
    reachable.emplace_back(tile.controller, r);
  }
  if (cfg.servo_from_box_centre) reach_options.servo_start = tiles.front().servo_start;
  std::vector<Eigen::Vector3d> balls;
  if (cfg.targets > 1) {
    // One tile: the part of the table in front of the right hand, as always; tiles: the table
    // the right arm reaches over its whole range (bench/reach/workspace_coverage). The left
    // arm's is its mirror image; both arms', the two together.
    demo::TableArea area =
        tiles.size() == 1 ? demo::TableArea{} : demo::TableArea{0.12, 0.34, -0.36, 0.08};
    if (both_arms) {
      area.y_max = -area.y_min;
    } else if (arms.front() == kinematics::Side::kLeft) {
      area = {area.x_min, area.x_max, -area.y_max, -area.y_min};
    }
    balls = demo::SampleReachableBalls(scenario, reachable, cfg.targets - 1, cfg.seed, area);
  }
  int succeeded = 0;
  summary["reaches"] = json::array();
  for (int i = 1; i <= cfg.targets; ++i) {
    if (i > 1) {
      const Eigen::Vector3d& p = balls[static_cast<std::size_t>(i - 2)];
      if (both_arms) demo::AllArmsHome(rig_list, tiles, home, reach_options.home_timeout_s);
      if (!demo::PlaceBall(rig, home, reach_options.home_timeout_s, p)) {
        progress.Say("reach {}: the ball cannot be put at ({:.3f}, {:.3f}, {:.3f}); skipped", i,
                     p.x(), p.y(), p.z());
        continue;
      }
    }
    reach_options.pictures = i <= 3;
    const TiledReach tiled = ReachWithTiles(rig_list, tiles, home, reach_options, i);
    const demo::ReachResult& r = tiled.result;
    for (auto& m : models)
      if (m.adapter) m.adapter->Process();
    json pictures;
    if (reach_options.pictures) {
      for (const auto& [when, p] : {std::pair{"start", &r.start}, std::pair{"end", &r.end}}) {
        for (const auto& [what, image] :
             {std::pair{"world", &p->world}, std::pair{"left", &p->left},
              std::pair{"right", &p->right}}) {
          if (image->empty()) continue;
          const std::string file = fmt::format("pictures/reach-{:02d}-{}-{}.png", i, when, what);
          report::WritePng(run_dir / file, *image);
          pictures[when][what] = file;
        }
      }
    }
    json reach_json = ReachJson(r, pictures);
    if (tiled.tile >= 0) reach_json["tile"] = tiles[static_cast<std::size_t>(tiled.tile)].name;
    if (tiled.tiles_tried.size() > 1) reach_json["tiles_tried"] = tiled.tiles_tried;
    summary["reaches"].push_back(reach_json);
    if (!r.refused.empty()) {
      progress.Say("reach {}/{}: not attempted — {}", i, cfg.targets, r.refused);
      continue;
    }
    report::WriteReachTelemetry(run_dir, i, r.telemetry);
    if (r.success) ++succeeded;
    progress.Say(
        "reach {}/{}{}: {} — {} after {:.2f} s ({} steps{}), image error {:.2f} px (truth {:.2f}), "
        "palm {:.1f} mm "
        "from its pre-grasp point, triangulation error {:.1f} mm",
        i, cfg.targets,
        tiles.size() > 1 && tiled.tile >= 0
            ? " with " + fmt::format("{}", fmt::join(tiled.tiles_tried, " then "))
            : std::string(),
        r.success ? "reached" : "FAILED", control::ToString(r.servo), r.time_s, r.steps,
        r.attempts > 1 ? fmt::format(", {} attempts", r.attempts) : "", r.image_error_px,
        r.true_image_error_px, 1000.0 * r.hand_target_distance_m, 1000.0 * r.triangulation_error_m);
  }
  timing["reaching_s"] = progress.elapsed() - t;
  summary["result"] = {{"reaches", cfg.targets},
                       {"succeeded", succeeded},
                       {"all_succeeded", succeeded == cfg.targets}};
  if (models.front().adapter) {
    const control::AdaptationStats a = models.front().adapter->stats();
    summary["adaptation"] = {{"frames", a.frames},
                             {"updates", a.updates},
                             {"published", a.published},
                             {"mean_abs_error_px", a.mean_abs_error_px}};
  }
  timing["total_s"] = progress.elapsed();
  summary["timing"] = timing;
  report::WriteSummary(run_dir, summary);
  const report::ReportFiles files = report::WriteReport(run_dir);
  for (const auto& w : files.warnings) progress.Say("report: {}", w);
  progress.Say("report: {} ({} plots); {} of {} reaches succeeded", files.markdown.string(),
               files.plots.size(), succeeded, cfg.targets);
  if (opt.json) fmt::print("{}\n", summary.dump(2));
  return succeeded == cfg.targets ? 0 : 1;
}

}  // namespace

void AddDemoVerb(CLI::App* app) {
  auto opt = std::make_shared<DemoOptions>();
  CLI::App* demo = app->add_subcommand(
      "demo",
      "Simulated robot learns its colours, babbles, learns its forward model, finds and "
      "triangulates the ball, reaches it, and writes a report");
  demo->add_option("--config", opt->config,
                   "Demo configuration (default: config/demo.yaml if present)");
  demo->add_flag("--quick", opt->quick,
                 "A small version (fewer babbling poses and epochs), for tests");
  demo->add_option("--targets", opt->targets,
                   "Reach N ball positions (the scenario's, then random reachable ones)")
      ->check(CLI::Range(1, 10000));
  demo->add_flag("--json", opt->json, "Print the summary as JSON on stdout");
  demo->add_option("--out", opt->out, "Report folder (default: runs/demo-DATE-TIME)");
  demo->add_option("--model", opt->model,
                   "Use this trained model file (the first tile's) or an earlier run's folder "
                   "(every tile's) instead of babbling and training");
  demo->add_option("--tiles", opt->tiles,
                   "Learn and use only the first N workspace tiles (default: the config's "
                   "tile_shifts_deg; --quick: 1)")
      ->check(CLI::Range(1, 1000));
  demo->add_flag("--oracle", opt->oracle,
                 "Diagnostic: servo with the exact kinematics instead of a learnt model");
  demo->add_option("--jacobian", opt->jacobian, "Servo Jacobian: model, model+broyden or broyden");
  demo->add_option("--seed", opt->seed, "Seed of the random ball positions");
  demo->add_option("--arm", opt->arm,
                   "Learn and reach with this arm only (default: the config's arms, both)")
      ->check(CLI::IsMember({"left", "right"}));
  demo->add_flag("--colours-only", opt->colours_only,
                 "Only learn the colours (colors.yaml in the --out folder, e.g. for cubreachd on "
                 "the simulator), then stop");
  demo->footer(
      "Exit status: 0 every reach succeeded; 1 a reach failed or was refused (the report says "
      "which and why); 2 an error (a bad configuration, a model that cannot be trained, ...).");
  demo->callback([opt] {
    int code = 0;
    try {
      code = RunDemo(*opt);
    } catch (const config::ConfigError&) {
      throw;  // exit 2 with its file, line and key
    } catch (const std::exception& e) {
      // Not a reach's result: a script reading only the status must not take it for one.
      throw ExitError{2, e.what()};
    }
    if (code != 0) throw ExitError{code, "not every reach succeeded (see the report)"};
  });
}

}  // namespace cubreach::cli
