// `cubreach calibrate record-head --config FILE --dir DIR`: what `calibrate eye-head` needs,
// recorded on the robot a daemon config names (cubreachd not running: this opens the robot
// itself). A chessboard is held still in front of the eyes; the head is taken, slowly and in
// position mode, the rest of the robot held, through --postures postures around the one it has
// (each joint within --span-deg of it, inside its limits less the limiter's margin), and at each,
// once it has settled, two pairs are saved (DIR/NNNNNN_left.png, NNNNNN_right.png) with the
// encoders (DIR/joints.jsonl: {"sequence", "joints": {"head", "torso"}} [rad]), the same for
// both: eye-head takes the last pair of each rest. Each posture's line says whether the board
// is in both eyes. Then the head goes back where it was.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/hold_loop.h"
#include "apps/cubreach/verbs.h"
#include "core/atomic_file.h"
#include "hal/backend_registry.h"
#include "vision/chessboard_calibration.h"

namespace cubreach::cli {

namespace {

struct RecordHeadOptions {
  std::filesystem::path config;
  std::filesystem::path dir;
  int postures{16};
  double span_deg{8.0};
  double speed_deg_s{10.0};
  double settle_s{1.0};
  unsigned seed{1};
  int rt_priority{0};
  double camera_timeout_s{5.0};
  std::string board{"9x6"};
  double square_m{0.025};
};

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

void SavePng(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png)) throw ExitError{1, path.string() + ": cannot encode"};
  files::WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

// Still: no head joint further than this from where it stood, for kStillFor. A few encoder
// ticks (the vergence's is 0.0034 deg) above a board's dither, far below what eye-head resolves.
constexpr double kStillRad = 0.02 * kRadPerDeg;
constexpr auto kStillFor = std::chrono::milliseconds(300);

double MaxChange(const std::vector<double>& a, const std::vector<double>& b) {
  double most = 0.0;
  for (std::size_t j = 0; j < a.size(); ++j) most = std::max(most, std::abs(a[j] - b[j]));
  return most;
}

// Holds until group `g` has been still for kStillFor (ExitError after 10 s).
void WaitUntilStill(HoldLoop* loop, std::size_t g) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  std::vector<double> from = loop->reading(g).position;
  auto since = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - since < kStillFor) {
    if (std::chrono::steady_clock::now() > deadline) {
      throw ExitError{1, "the head did not come to rest within 10 s"};
    }
    loop->CycleOrFail("head");
    if (MaxChange(loop->reading(g).position, from) >= kStillRad) {
      from = loop->reading(g).position;
      since = std::chrono::steady_clock::now();
    }
  }
}

void RecordHead(const RecordHeadOptions& o) {
  SetLoopPriority(o.rt_priority, "the recording");
  app::RegisterBackends();
  app::DaemonConfig config;
  try {
    config = app::LoadDaemonConfig(o.config);
  } catch (const std::exception& e) {
    throw ExitError{2, e.what()};
  }
  const vision::Chessboard board = ParseChessboard(o.board, o.square_m);
  std::unique_ptr<hal::Robot> robot;
  try {
    robot = hal::Robots().Create(config.robot);
  } catch (const std::exception& e) {
    throw ExitError{1, e.what()};
  }
  if (const hal::ConfigureResult r = robot->Configure(); r.status != hal::Status::kOk) {
    throw ExitError{1, r.message};
  }
  std::unique_ptr<hal::StereoCamera> own;
  hal::StereoCamera* camera = robot->cameras();
  if (config.cameras.backend != app::kRobotCameras) {
    std::string name;
    own = OpenConfiguredCameras(config, o.config, &name);
    camera = own.get();
  }
  if (camera == nullptr) {
    throw ExitError{1, fmt::format("{}: no cameras (the {} backend has none of its own)",
                                   o.config.string(), config.robot.backend)};
  }
  ReadUntilFresh(*robot, config.loop.period_s, std::chrono::seconds(1));
  HoldLoop loop(*robot, config.loop.period_s, [](const std::string& step, const std::string& f) {
    throw ExitError{1, fmt::format("{}: {}", step, f)};
  });
  if (const std::string why = loop.HoldEveryGroup(); !why.empty()) throw ExitError{1, why};
  std::size_t head = 0;
  if (loop.find("head", &head) == nullptr || loop.group(head).num_joints() != 6) {
    throw ExitError{1, "the robot has no held 6-joint 'head' group to move"};
  }
  // Read whether held or locked (the simulator's); without one, controller.torso_deg.
  hal::JointGroup* torso = robot->joint_group("torso");
  if (torso != nullptr && torso->num_joints() != 3) torso = nullptr;
  hal::JointState torso_state;
  torso_state.Resize(3);
  std::filesystem::create_directories(o.dir);

  const std::vector<double> rest = loop.target(head).position;
  const auto limits = loop.group(head).limits();
  const double margin = config.limits.position_margin_deg * kRadPerDeg;
  double speed = o.speed_deg_s * kRadPerDeg;
  for (const hal::JointLimits& l : limits) {
    speed = std::min(speed, VelocityCap(config.limits, l.max_velocity));
  }
  std::mt19937 random(o.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::string joints_jsonl;
  int saved = 0, with_board = 0;
  hal::StereoFrame frame;
  for (int k = 0; k < o.postures; ++k) {
    std::vector<double> goal = rest;
    for (std::size_t j = 0; j < goal.size(); ++j) {
      goal[j] = std::clamp(rest[j] + o.span_deg * kRadPerDeg * unit(random),
                           limits[j].min_position + margin, limits[j].max_position - margin);
    }
    loop.Ramp(head, goal, speed, std::chrono::duration<double>(o.settle_s), "head");
    // Two grabs for each pair: the first may return one that waited in the camera.
    const auto grab = [&](hal::StereoFrame* pair) {
      return loop.CycleWhile(
          [&] {
            hal::Status s = hal::Status::kOk;
            for (int i = 0; i < 2 && s == hal::Status::kOk; ++i) {
              s = camera->Grab(&frame, static_cast<std::int64_t>(o.camera_timeout_s * 1e9));
            }
            if (s == hal::Status::kOk) {
              *pair = frame;
              pair->left = frame.left.clone();
              pair->right = frame.right.clone();
            }
            return s;
          },
          "camera");
    };
    // Both pairs with the head at rest, and the encoders as they read then, the same line for
    // both (eye-head takes the last pair of a rest: the same encoders as the pair before). A
    // head still settling (or a simulator lagging the wall clock) is waited for, and a pair
    // taken while it moved is taken again.
    std::array<hal::StereoFrame, 2> pairs;
    std::vector<double> at;
    bool steady = false;
    for (int attempt = 0; attempt < 5 && !steady; ++attempt) {
      WaitUntilStill(&loop, head);
      at = loop.reading(head).position;
      for (hal::StereoFrame& pair : pairs) {
        if (const hal::Status s = grab(&pair); s != hal::Status::kOk) {
          throw ExitError{
              1,
              fmt::format("posture {}: no pair in {} s: {}", k + 1, o.camera_timeout_s,
                          camera->last_error().empty() ? hal::ToString(s) : camera->last_error())};
        }
      }
      steady = MaxChange(loop.reading(head).position, at) < kStillRad;
    }
    if (!steady) {
      throw ExitError{1, fmt::format("posture {}: the head moved while each of five tries took "
                                     "its pairs",
                                     k + 1)};
    }
    std::vector<double> torso_rad(3, 0.0);
    if (torso != nullptr) torso->Read(&torso_state);
    for (std::size_t i = 0; i < 3; ++i) {
      torso_rad[i] =
          torso != nullptr ? torso_state.position[i] : config.controller.torso_deg[i] * kRadPerDeg;
    }
    const nlohmann::json joints = {{"head", at}, {"torso", torso_rad}};
    for (const hal::StereoFrame& pair : pairs) {
      const int sequence = saved++;
      SavePng(o.dir / fmt::format("{:06}_left.png", sequence), pair.left);
      SavePng(o.dir / fmt::format("{:06}_right.png", sequence), pair.right);
      joints_jsonl += nlohmann::json{{"sequence", sequence}, {"joints", joints}}.dump() + "\n";
    }
    const bool seen = !vision::FindChessboard(pairs[1].left, board).empty() &&
                      !vision::FindChessboard(pairs[1].right, board).empty();
    with_board += seen;
    files::WriteFileAtomically(o.dir / "joints.jsonl", joints_jsonl);
    std::vector<double> deg;
    for (double q : joints["head"]) deg.push_back(q / kRadPerDeg);
    fmt::print("posture {}/{}: head [{:.1f}] deg; pairs {:06}, {:06}; the board {}\n", k + 1,
               o.postures, fmt::join(deg, ", "), saved - 2, saved - 1,
               seen ? "in both eyes" : "NOT in both eyes");
    std::fflush(stdout);
  }
  loop.Ramp(head, rest, speed, std::chrono::milliseconds(300), "head");
  fmt::print(
      "{}: {} postures, {} with the board in both eyes; the head back where it was.\n"
      "Next: cubreach calibrate eye-head --dir {} --board {} --square {}\n",
      o.dir.string(), o.postures, with_board, o.dir.string(), o.board, o.square_m);
}

}  // namespace

void AddRecordHeadVerb(CLI::App* calibrate) {
  auto o = std::make_shared<RecordHeadOptions>();
  CLI::App* r = calibrate->add_subcommand(
      "record-head",
      "Record what calibrate eye-head needs on the robot: a chessboard held still, the head "
      "moved slowly through postures, pairs and encoders saved (cubreachd must not be running)");
  r->add_option("--config", o->config, "The daemon config (cubreachd's)")
      ->required()
      ->check(CLI::ExistingFile);
  r->add_option("--dir", o->dir, "The folder the pairs and joints.jsonl go to")->required();
  r->add_option("--postures", o->postures, "How many head postures")
      ->check(CLI::Range(2, 200))
      ->capture_default_str();
  r->add_option("--span-deg", o->span_deg, "Each head joint within this of where it is [deg]")
      ->check(CLI::Range(0.5, 30.0))
      ->capture_default_str();
  r->add_option("--speed", o->speed_deg_s, "The head's speed [deg/s] (at most the limits' cap)")
      ->check(CLI::Range(0.5, 60.0))
      ->capture_default_str();
  r->add_option("--settle-s", o->settle_s, "Wait this long at each posture [s]")
      ->check(CLI::Range(0.0, 30.0))
      ->capture_default_str();
  r->add_option("--seed", o->seed, "The postures' random seed")->capture_default_str();
  r->add_option("--rt-priority", o->rt_priority,
                "SCHED_FIFO priority of the recording's loop, as cubreachd's (0: normal)")
      ->check(CLI::Range(0, 99));
  r->add_option("--camera-timeout", o->camera_timeout_s, "Wait this long for a pair [s]")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  AddChessboardOptions(r, &o->board, &o->square_m);
  r->callback([o] { RecordHead(*o); });
}

}  // namespace cubreach::cli
