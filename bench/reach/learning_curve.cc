// Learning curve of the forward model: held-out RMSE per output against the number of babbling
// poses (100, 200, 500, 1000, 2000, 5000), with the training time per size.
//
// The data come from babbling on the simulator (ODE physics, EGL rendering, the vision pipeline on
// the rendered images, lock-step), once for the largest size; each size trains on a prefix of the
// same Sobol' sequence and is scored on the same held-out poses (a separate stretch of the
// sequence). Beside each figure, the anchor from the same run: the same recipe trained on the
// simulator's exact marker projections at the same poses (ground truth, not vision), which
// separates the model's own approximation error from the detection noise, and the floor
// (1 px RMS per output from at most 3,000 poses).
//
// With --head-range, every pose (held-out ones too) also moves the head to a random posture
// within ± those degrees of the scenario's (babbling.head_range_deg: neck pitch, roll, yaw,
// eyes tilt, version, vergence); the models learn in the reference view and are scored in the
// images each held-out pose was taken in, through the eyes' kinematics.
//
//   learning_curve [--sizes 100,200,500,1000,2000,5000] [--held-out 500] [--radius R]
//                  [--epochs N] [--head-range 6,0,8,5,5,0]

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/imgproc.hpp>

#include "apps/common/demo_config.h"
#include "apps/common/reach_session.h"
#include "control/babbling/babbler.h"
#include "control/dataset.h"
#include "control/forward_model.h"
#include "sim/renderer.h"
#include "sim/scenario.h"
#include "sim/sim_robot.h"
#include "sim/simulation.h"
#include "vision/color_database.h"
#include "vision/color_model.h"
#include "vision/pipeline.h"

namespace {

using namespace cubreach;
using namespace cubreach::control;
std::size_t Sz(int i) { return static_cast<std::size_t>(i); }

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Babbles `count` poses from index `first` on the simulator; returns the vision dataset and, in
// `exact`, the same poses with the true projections of the markers the vision kept.
BabblingDataset Babble(std::int64_t first, int count, const std::array<double, 6>& head_range_deg,
                       BabblingDataset* exact, kinematics::IcubKinematics* kin) {
  sim::Scenario scenario;
  scenario.name = "default";
  sim::SimulationOptions sopt;
  sopt.render = false;
  auto simulation = std::make_shared<sim::Simulation>(scenario, sopt);
  auto robot = sim::MakeSimRobot(simulation);
  // As the demo does: the workspace cleared while the arm babbles (a hand that knocks the ball
  // off the table sends it falling for ever, and the simulation stops).
  demo::PutBallAside(simulation->world());
  sim::Renderer renderer(simulation->scene());
  hal::JointGroup* arm = robot->joint_group(hal::kRightArm);
  hal::JointGroup* head = robot->joint_group(hal::kHead);
  for (hal::JointGroup* g : {arm, head}) {
    g->Enable();
    g->SetControlMode(hal::ControlMode::kPosition);
  }
  hal::JointState arm_state, head_state;
  arm_state.Resize(arm->num_joints());
  head_state.Resize(head->num_joints());
  head->Read(&head_state);
  head->WritePositions(head_state.position);
  *kin = simulation->kinematics();
  BabblingConfig bc;
  bc.num_poses = count;
  bc.head_range_deg = head_range_deg;
  // Its own draw of head postures for the held-out stretch.
  bc.seed = first == 0 ? 1 : 2;
  const std::vector<hal::JointLimits> limits(arm->limits().begin(), arm->limits().end());
  auto babbler = std::make_unique<Babbler>(bc, limits);
  // The demo's colours: learnt from its rendered views with ground-truth masks, in a world of
  // its own that renders (this one renders only the babbling's captures).
  vision::ColorDatabase colours;
  {
    sim::SimulationOptions colour_options;
    auto colour_robot =
        sim::MakeSimRobot(std::make_shared<sim::Simulation>(scenario, colour_options));
    std::vector<std::array<double, 7>> postures;
    for (const auto& p : demo::DemoConfig{}.colour_postures_deg) {
      std::array<double, 7> r{};
      for (std::size_t j = 0; j < 7; ++j) r[j] = p[j] * std::numbers::pi / 180.0;
      postures.push_back(r);
    }
    colours = demo::LearnColours(*colour_robot, postures).database;
  }
  const std::vector<std::string> names = demo::ObjectColourNames(scenario);
  vision::PipelineConfig pc;
  for (const std::string& n : names) pc.objects.push_back({.color = n});
  vision::Pipeline pipeline(colours, pc);
  bc.marker_objects.clear();
  for (int m = 0; m < static_cast<int>(scenario.robot.markers.size()); ++m) {
    bc.marker_objects.push_back(static_cast<int>(names.size() - scenario.robot.markers.size()) + m);
  }
  babbler = std::make_unique<Babbler>(bc, limits);
  DatasetHeader header;
  header.SetHeadMoves(bc.head_moves());
  header.robot = scenario.name;
  for (int j = 0; j < 6; ++j) header.joint_names.push_back(arm->joint_names()[Sz(j)]);
  header.held_joint = {arm->joint_names()[6], babbler->wrist_yaw()};
  for (int i = 0; i < 6; ++i) header.head_rad[Sz(i)] = head_state.position[Sz(i)];
  const hal::CameraIntrinsics k = sim::EyeIntrinsics(scenario.cameras);
  header.cameras = {DatasetCamera::FromIntrinsics(k), DatasetCamera::FromIntrinsics(k)};
  for (const auto& m : scenario.robot.markers) header.markers.push_back({m.name, m.position});
  BabblingDataset data(header, "simulator");
  *exact = BabblingDataset(header, "simulator ground truth");

  sim::ScenePose pose;
  sim::GroundTruth truth = simulation->world().MakeGroundTruth();
  sim::GroundTruth frame_truth = truth;
  hal::StereoFrame frame;
  vision::StereoDetections detections{};
  bool have = false;
  std::int64_t last_frame = -33'333'333;
  babbler->Start(first);
  ArmCommand cmd;
  while (!babbler->done() && simulation->healthy()) {
    const std::int64_t now = robot->now_ns();
    arm->Read(&arm_state);
    head->Read(&head_state);
    if (babbler->phase() == BabblerPhase::kCapturing && now - last_frame >= 33'333'333) {
      simulation->world().CapturePose(&pose);
      simulation->world().ComputeGroundTruth(&frame_truth);
      renderer.RenderStereo(pose, &frame.left, &frame.right);
      frame.left_capture_ns = frame.right_capture_ns = now;
      ++frame.sequence;
      pipeline.Detect(frame, nullptr, &detections);
      detections.eyes[0].capture_ns = detections.eyes[1].capture_ns = now;
      detections.sequence = frame.sequence;
      have = true;
      last_frame = now;
    }
    babbler->Cycle({now, arm_state.position, arm_state.velocity, head_state.position,
                    have ? &detections : nullptr, {}},
                   &cmd);
    ApplyArmCommand(cmd, arm);
    if (cmd.new_head_target) {
      head->SetReferenceVelocities(std::vector<double>(6, bc.head_speed_deg_s * std::numbers::pi / 180.0));
      head->WritePositions(cmd.head_position);
    }
    robot->Step(1'000'000);
    Capture c;
    while (babbler->TryPopCapture(&c)) {
      data.Add(c);
      // The same markers, at their true projections (the frame's instant).
      Capture t = c;
      for (int m = 0; m < c.num_markers; ++m) {
        for (int e = 0; e < 2; ++e) {
          if (!c.markers[Sz(m)].seen[Sz(e)]) continue;
          t.markers[Sz(m)].u_px[Sz(e)] = frame_truth.markers[Sz(m)].uv[Sz(e)].x();
          t.markers[Sz(m)].v_px[Sz(e)] = frame_truth.markers[Sz(m)].uv[Sz(e)].y();
        }
      }
      exact->Add(t);
    }
  }
  if (!simulation->healthy()) throw std::runtime_error("the simulation failed: " + simulation->failure());
  return data;
}

BabblingDataset Prefix(const BabblingDataset& d, std::int64_t first, int poses) {
  BabblingDataset out(d.header(), d.source());
  for (const Observation& o : d.observations()) {
    if (o.pose < first + poses) out.Add(o);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes = {100, 200, 500, 1000, 2000, 5000};
  int held_out = 500;
  TrainForwardOptions options;
  options.check_fraction = 0.0;  // scored on the separate held-out poses instead
  std::array<double, 6> head_range_deg{};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--sizes") {
      sizes.clear();
      std::string s = next();
      for (std::size_t p = 0; p < s.size();) {
        const std::size_t c = s.find(',', p);
        sizes.push_back(std::atoi(s.substr(p, c - p).c_str()));
        p = c == std::string::npos ? s.size() : c + 1;
      }
    } else if (a == "--held-out") {
      held_out = std::atoi(next().c_str());
    } else if (a == "--radius") {
      options.radius = std::atof(next().c_str());
    } else if (a == "--epochs") {
      options.epochs = std::atoi(next().c_str());
    } else if (a == "--head-range") {
      const std::string s = next();
      std::size_t p = 0;
      for (double& r : head_range_deg) {
        const std::size_t c = s.find(',', p);
        r = std::atof(s.substr(p, c - p).c_str());
        p = c == std::string::npos ? s.size() : c + 1;
      }
    } else {
      std::fprintf(stderr,
                   "usage: %s [--sizes a,b,...] [--held-out N] [--radius R] [--epochs N] "
                   "[--head-range a,b,c,d,e,f]\n",
                   argv[0]);
      return 2;
    }
  }
  std::sort(sizes.begin(), sizes.end());
  const int largest = sizes.back();
  constexpr std::int64_t kHeldOutFirst = 1 << 20;  // a stretch of the sequence no size reaches

  std::printf("Forward-model learning curve on the simulator (default scenario, 320x240 eyes).\n");
  const auto t0 = std::chrono::steady_clock::now();
  BabblingDataset exact_train, exact_check;
  kinematics::IcubKinematics kin;
  const BabblingDataset train = Babble(0, largest, head_range_deg, &exact_train, &kin);
  options.eye_kinematics = &kin;
  const double babble_s = Since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  const BabblingDataset check = Babble(kHeldOutFirst, held_out, head_range_deg, &exact_check, &kin);
  if (train.header().head_moves()) {
    // What the encoders said at the captures, not what was asked.
    std::array<double, 6> widest{};
    for (const Observation& o : train.observations()) {
      for (std::size_t i = 0; i < 6; ++i) {
        widest[i] = std::max(widest[i], std::fabs(o.head[i] - train.header().head_rad[i]) *
                                            180.0 / std::numbers::pi);
      }
    }
    std::printf("the head moves: ±[%s] deg asked per pose around the scenario's posture, "
                "[%s] deg the widest measured\n",
                fmt::format("{}", fmt::join(head_range_deg, ", ")).c_str(),
                fmt::format("{:.1f}", fmt::join(widest, ", ")).c_str());
  }
  std::printf("babbled %d + %d held-out poses in %.1f + %.1f s (%d + %d with a marker in view)\n\n",
              largest, held_out, babble_s, Since(t1), train.num_poses(), check.num_poses());

  std::printf("%6s %7s | %-31s | %-31s | %6s %8s\n", "poses", "obs", "held-out RMSE, vision [px]",
              "anchor: exact projections [px]", "rules", "train s");
  std::printf("%6s %7s | %7s %7s %7s %7s | %7s %7s %7s %7s | %6s %8s\n", "", "", "u_L", "v_L", "u_R",
              "v_R", "u_L", "v_L", "u_R", "v_R", "(u_L)", "");
  bool floor_met = true;
  bool floor_measured = false;
  for (int n : sizes) {
    const BabblingDataset d = Prefix(train, 0, n);
    const BabblingDataset de = Prefix(exact_train, 0, n);
    const auto ts = std::chrono::steady_clock::now();
    const ForwardModelBundle b = TrainForwardModel(d, options);
    const double train_s = Since(ts);
    const ForwardModelBundle be = TrainForwardModel(de, options);
    const auto r = EvaluateForwardModel(b, check, &kin);
    const auto re = EvaluateForwardModel(be, exact_check, &kin);
    std::printf("%6d %7zu | %7.3f %7.3f %7.3f %7.3f | %7.3f %7.3f %7.3f %7.3f | %6d %8.2f\n", n,
                d.observations().size(), r[0], r[1], r[2], r[3], re[0], re[1], re[2], re[3],
                b.report.outputs[0].rules, train_s);
    if (n <= 3000 && n >= 1000) {
      floor_measured = true;
      for (double v : r) floor_met = floor_met && v < 1.0;
    }
  }
  std::printf("\nissue floor: < 1 px RMS per output from at most 3,000 poses: %s\n",
              !floor_measured ? "not measured (no size of 1,000 to 3,000 poses)"
              : floor_met     ? "met"
                              : "NOT met");
  return 0;
}
