// `cubreach bringup check --config FILE`: the bring-up checklist's steps that need no person
// (docs/bring-up.md), in the order a careful person takes them, each one PASS / FAIL / SKIP
// line. The daemon must not be running: this opens the robot itself, as cubreachd would.
//
//   config    the file loads and validates (file, line, key otherwise)
//   boards    the robot backend opens (on CAN: every board answers GET_FIRMWARE_VERSION with
//             our protocol, and broadcasts); then every board is heard afresh (Configure)
//   encoders  every joint reads without a fault and inside its limits (a reading far outside
//             is a wrong encoder sign or zero)
//   limits    the set-point limiter's caps in force, per group (information)
//   hold      every group that takes commands holds its measured posture in position mode for
//             0.25 s + --hold-s: after the first 0.25 s no joint is further than
//             --max-drift-deg from it, and no fault. Left held.
//   cameras   the config's cameras give a pair (its size, the intrinsics and where from); real
//             cameras (`opencv`, `files`) must have their calibration files
//   colours   the ball (vision.objects[0]) found in both eyes; which markers are seen, reported
//   jog       with --jog: each joint named, one at a time, moved --jog-deg and back at
//             --jog-speed, slowly, in position mode, the others held. The encoder must follow
//             the command and no other joint move; what the operator should see is printed
//             (the hand's motion, the eyes' turn, from the kinematics), and the eyes check it:
//             the markers' image motion against the motion the kinematics predicts, and against
//             the opposite one (a joint that reads right but turns the wrong way: a wrong
//             encoder sign with a zero that makes the reading plausible). --ask waits for the
//             operator's y/n at each joint.
//
// Exit 0 when nothing failed, 1 at the first failure (later steps that depend on it are not
// run), 2 for a bad command line.

#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <future>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <yaml-cpp/yaml.h>

#include "apps/common/daemon_config.h"
#include "apps/cubreach/hold_loop.h"
#include "apps/cubreach/verbs.h"
#include "apps/cubreachd/activities.h"
#include "control/feature_model.h"
#include "control/gaze/stereo_rig.h"
#include "control/safety/workspace_guard.h"
#include "hal/backend_registry.h"
#include "kinematics/frames.h"
#include "vision/color_database.h"
#include "vision/pipeline.h"

namespace cubreach::cli {

namespace {

struct BringupOptions {
  std::filesystem::path config;
  int rt_priority{0};  ///< SCHED_FIFO for the check's reads and hold, as cubreachd's loop
  double hold_s{1.0};
  double max_drift_deg{0.5};
  double camera_timeout_s{5.0};
  std::vector<std::string> jog;  ///< joints to move one at a time; "all": every one held
  double jog_deg{5.0};
  double jog_speed_deg_s{2.0};
  bool ask{false};  ///< wait for the operator's y/n after each jog
};

double Rad(double deg) {
  return deg * std::numbers::pi / 180.0;
}

double Deg(double rad) {
  return rad * 180.0 / std::numbers::pi;
}

class Report {
 public:
  void Pass(const std::string& step, const std::string& detail) { Line("PASS", step, detail); }
  void Skip(const std::string& step, const std::string& detail) { Line("SKIP", step, detail); }
  [[noreturn]] void Fail(const std::string& step, const std::string& detail) {
    Line("FAIL", step, detail);
    throw ExitError{1, fmt::format("bring-up check failed at '{}'", step)};
  }

 private:
  static void Line(const char* verdict, const std::string& step, const std::string& detail) {
    fmt::print("{}  {:<9} {}\n", verdict, step, detail);
    std::fflush(stdout);
  }
};

std::vector<hal::JointGroup*> Groups(const hal::Robot& robot) {
  std::vector<hal::JointGroup*> groups;
  for (const std::string& name : robot.joint_group_names())
    groups.push_back(robot.joint_group(name));
  return groups;
}

hal::JointState ReadGroup(hal::JointGroup& group) {
  hal::JointState state;
  state.Resize(group.num_joints());
  group.Read(&state);
  return state;
}

void CheckEncoders(hal::Robot& robot, Report* report) {
  constexpr double kTolerance = 2.0 * std::numbers::pi / 180.0;  // a board may overshoot a stop
  std::vector<std::string> wrong;
  std::string summary;
  for (hal::JointGroup* group : Groups(robot)) {
    const hal::JointState state = ReadGroup(*group);
    const auto names = group->joint_names();
    const auto limits = group->limits();
    for (std::size_t j = 0; j < state.position.size(); ++j) {
      const double q = state.position[j];
      if (state.faults[j] != hal::kNoFault) {
        wrong.push_back(fmt::format("{} {} ({})", group->name(), names[j],
                                    hal::DescribeFaults(state.faults[j])));
      } else if (!std::isfinite(q) || q < limits[j].min_position - kTolerance ||
                 q > limits[j].max_position + kTolerance) {
        wrong.push_back(fmt::format(
            "{} reads {:.1f} deg, outside its limits [{:.1f}, {:.1f}] deg (a wrong encoder "
            "sign or zero?)",
            names[j], Deg(q), Deg(limits[j].min_position), Deg(limits[j].max_position)));
      }
    }
    summary += fmt::format("{}{} {} joints", summary.empty() ? "" : ", ", group->name(),
                           state.position.size());
  }
  if (!wrong.empty()) report->Fail("encoders", fmt::format("{}", fmt::join(wrong, "; ")));
  report->Pass("encoders", summary + ", every one without a fault and inside its limits");
}

void CheckLimits(const app::DaemonConfig& config, hal::Robot& robot, Report* report) {
  std::string caps;
  for (hal::JointGroup* group : Groups(robot)) {
    double fastest = 0.0;
    for (const hal::JointLimits& l : group->limits()) fastest = std::max(fastest, l.max_velocity);
    caps += fmt::format("{}{} {:.0f} deg/s", caps.empty() ? "" : ", ", group->name(),
                        Deg(VelocityCap(config.limits, fastest)));
  }
  report->Pass("limits", fmt::format("set-points {} deg inside the joint limits, at most {}",
                                     config.limits.position_margin_deg, caps));
}

void CheckHold(const BringupOptions& o, HoldLoop* loop, Report* report) {
  if (const std::string why = loop->HoldEveryGroup(); !why.empty()) report->Fail("hold", why);
  // An arm idle until now may be sagging when the hold begins: the drift counts from a quarter
  // of a second on, once the boards have taken it.
  const auto begin = std::chrono::steady_clock::now();
  const auto settled = begin + std::chrono::milliseconds(250);
  const auto end = settled + std::chrono::duration<double>(o.hold_s);
  double drift = 0.0;
  std::string worst;
  while (std::chrono::steady_clock::now() < end) {
    loop->CycleOrFail("hold");
    if (std::chrono::steady_clock::now() <= settled) continue;
    for (std::size_t g = 0; g < loop->size(); ++g) {
      const hal::JointState& now = loop->reading(g);
      for (std::size_t j = 0; j < now.position.size(); ++j) {
        const double d = std::abs(Deg(now.position[j] - loop->target(g).position[j]));
        if (d > drift) {
          drift = d;
          worst = loop->group(g).joint_names()[j];
        }
      }
    }
  }
  if (drift > o.max_drift_deg) {
    report->Fail("hold", fmt::format("{} moved {:.2f} deg while held (bound {} deg)", worst, drift,
                                     o.max_drift_deg));
  }
  report->Pass("hold",
               fmt::format("{} groups held {} s in position mode, the arm moved at most "
                           "{:.2f} deg{}{}; left held",
                           loop->size(), o.hold_s, drift,
                           worst.empty() ? "" : fmt::format(" ({})", worst), loop->grace().Note()));
}

// The eyes, kept open for the jog: the config's cameras (or the robot backend's own), their
// first pair.
struct Eyes {
  std::unique_ptr<hal::StereoCamera> own;
  hal::StereoCamera* camera{nullptr};
  hal::StereoFrame frame;
};

// The eyes with a first pair, or none (the step says why).
std::optional<Eyes> CheckCameras(const app::DaemonConfig& config, const BringupOptions& o,
                                 hal::Robot& robot, Report* report) {
  Eyes eyes;
  std::string from = config.cameras.backend;
  if (config.cameras.backend == app::kRobotCameras) {
    eyes.camera = robot.cameras();
    from = fmt::format("the {} backend's own", config.robot.backend);
    if (eyes.camera == nullptr) {
      report->Skip("cameras", fmt::format("the {} backend has no cameras and the config names none",
                                          config.robot.backend));
      return std::nullopt;
    }
  } else {
    try {
      eyes.own = hal::Cameras().Create(config.cameras);
    } catch (const std::exception& e) {
      report->Fail("cameras", e.what());
    }
    eyes.camera = eyes.own.get();
  }
  hal::StereoCamera* camera = eyes.camera;
  hal::StereoFrame& frame = eyes.frame;
  const hal::Status status =
      camera->Grab(&frame, static_cast<std::int64_t>(o.camera_timeout_s * 1e9));
  if (status != hal::Status::kOk) {
    const std::string why = camera->last_error();
    report->Fail("cameras", fmt::format("no pair from {} in {} s: {}", from, o.camera_timeout_s,
                                        why.empty() ? std::string(hal::ToString(status)) : why));
  }
  const hal::CameraIntrinsics k = camera->intrinsics(hal::Eye::kLeft);
  const std::string got = fmt::format("pair {} from {}: {}x{}, fx {:.1f} fy {:.1f}", frame.sequence,
                                      from, frame.left.cols, frame.left.rows, k.fx, k.fy);
  // Real cameras (`opencv`, and `files` recorded from them) need their calibration: without it
  // the eyes get the iCub's nominal intrinsics, and triangulation is off by their error.
  std::string calibration;
  if (config.cameras.backend == "opencv" || config.cameras.backend == "files") {
    const YAML::Node& options = config.cameras.options.node;
    const auto file = [&](const char* key) {
      return options && options.IsMap() && options[key] ? options[key].as<std::string>() : "";
    };
    if (file("left_calibration").empty() || file("right_calibration").empty()) {
      report->Fail("cameras", fmt::format("{}, but not calibrated: cameras.options."
                                          "left_calibration and right_calibration are not both "
                                          "set, so the eyes have the iCub's nominal intrinsics; "
                                          "calibrate them (cubreach camera calibrate, "
                                          "docs/cameras.md)",
                                          got));
    }
    calibration = fmt::format(", calibrated by {}", file("left_calibration"));
  }
  report->Pass("cameras", got + calibration);
  frame.left = frame.left.clone();  // the camera's buffers are reused by the next grab
  frame.right = frame.right.clone();
  return eyes;
}

// The vision pipeline of the config's colours and objects (for the jog), or none.
std::unique_ptr<vision::Pipeline> CheckColours(const app::DaemonConfig& config,
                                               const hal::StereoFrame& frame, Report* report) {
  if (config.vision.colors.empty() || config.vision.objects.empty()) {
    report->Skip("colours", "no vision.colors or vision.objects in the config");
    return nullptr;
  }
  vision::ColorDatabase db;
  try {
    db = vision::ColorDatabase::Load(config.vision.colors);
  } catch (const std::exception& e) {
    report->Fail("colours", e.what());
  }
  vision::PipelineConfig pipeline_config;
  pipeline_config.objects = config.vision.objects;
  std::unique_ptr<vision::Pipeline> pipeline;
  try {
    pipeline = std::make_unique<vision::Pipeline>(db, pipeline_config);
  } catch (const std::exception& e) {
    report->Fail("colours", e.what());
  }
  std::array<vision::EyeDetections, 2> eyes;
  pipeline->Detect(frame.left, &eyes[0]);
  pipeline->Detect(frame.right, &eyes[1]);
  // Object 0 is the ball: it must be seen. The markers are reported: which of them the eyes
  // see depends on the hand's posture (the palm faces the table in the simulator's).
  const auto where = [&](std::size_t i) {
    const vision::Detection& l = eyes[0].objects[i];
    const vision::Detection& r = eyes[1].objects[i];
    if (l.found && r.found) {
      return fmt::format("({:.0f}, {:.0f} | {:.0f}, {:.0f})", l.u_px, l.v_px, r.u_px, r.v_px);
    }
    return std::string(!l.found && !r.found ? "in neither eye"
                       : l.found            ? "not in the right eye"
                                            : "not in the left eye");
  };
  const std::string& ball = config.vision.objects[0].color;
  if (!eyes[0].objects[0].found || !eyes[1].objects[0].found) {
    report->Fail("colours", fmt::format("the {} {} (in view? its colour learnt under this light? "
                                        "docs/calibration.md)",
                                        ball, where(0)));
  }
  std::vector<std::string> seen, unseen;
  for (std::size_t i = 1; i < config.vision.objects.size(); ++i) {
    const std::string& name = config.vision.objects[i].color;
    (eyes[0].objects[i].found && eyes[1].objects[i].found ? seen : unseen).push_back(name);
  }
  report->Pass("colours",
               fmt::format("the {} in both eyes at {}; markers in both: {}{}", ball, where(0),
                           seen.empty() ? "none" : fmt::format("{}", fmt::join(seen, ", ")),
                           unseen.empty() ? ""
                                          : fmt::format(" (not: {}; turn the hand to the eyes "
                                                        "to check them)",
                                                        fmt::join(unseen, ", "))));
  return pipeline;
}

// --- jog: one joint at a time ------------------------------------------------------------------

// The robot's posture as the kinematics takes it, from the held groups' readings (or targets).
// A torso without a group stands at controller.torso_deg; a missing head or arm at zero.
struct Posture {
  kinematics::TorsoAngles torso{};
  kinematics::HeadAngles head{};
  std::array<kinematics::ArmAngles, 2> arms{};  ///< kinematics::Side order: left, right
};

std::optional<kinematics::Side> ArmSide(const std::string& group) {
  if (group == "left_arm") return kinematics::Side::kLeft;
  if (group == "right_arm") return kinematics::Side::kRight;
  return std::nullopt;
}

Posture PostureOf(const app::DaemonConfig& config, const HoldLoop& loop,
                  const std::vector<hal::JointState>& states) {
  Posture p;
  for (std::size_t i = 0; i < 3; ++i) p.torso[i] = Rad(config.controller.torso_deg[i]);
  const auto copy = [](const hal::JointState& s, auto* to) {
    for (std::size_t j = 0; j < std::min(to->size(), s.position.size()); ++j) {
      (*to)[j] = s.position[j];
    }
  };
  for (std::size_t g = 0; g < loop.size(); ++g) {
    const std::string name = loop.group(g).name();
    if (name == "torso") copy(states[g], &p.torso);
    if (name == "head") copy(states[g], &p.head);
    if (const auto side = ArmSide(name)) copy(states[g], &p.arms[static_cast<std::size_t>(*side)]);
  }
  return p;
}

// What the operator should see when the robot goes from `before` to `after`, in the world
// frame (x forward, y to the robot's left, z up): each hand's motion, each eye's turn.
std::string ExpectedMotion(const kinematics::IcubKinematics& kin, const Posture& before,
                           const Posture& after) {
  std::vector<std::string> parts;
  const auto axes = [](const Eigen::Vector3d& d, const char* plus[3], const char* minus[3]) {
    std::vector<std::string> words;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(d[i]) >= 0.002) {
        words.push_back(
            fmt::format("{:.1f} cm {}", std::abs(d[i]) * 100, d[i] > 0 ? plus[i] : minus[i]));
      }
    }
    return words;
  };
  static const char* kPlus[3] = {"forward", "to the robot's left", "up"};
  static const char* kMinus[3] = {"back", "to the robot's right", "down"};
  for (const kinematics::Side side : {kinematics::Side::kRight, kinematics::Side::kLeft}) {
    const std::size_t s = static_cast<std::size_t>(side);
    const Eigen::Vector3d d = kin.X_WorldHand(side, after.torso, after.arms[s]).translation() -
                              kin.X_WorldHand(side, before.torso, before.arms[s]).translation();
    const std::vector<std::string> words = axes(d, kPlus, kMinus);
    if (!words.empty()) {
      parts.push_back(fmt::format("the {} hand {}",
                                  side == kinematics::Side::kRight ? "right" : "left",
                                  fmt::join(words, ", ")));
    }
  }
  for (const kinematics::Side side : {kinematics::Side::kLeft, kinematics::Side::kRight}) {
    const Eigen::Vector3d a = kin.X_WorldCamera(side, before.torso, before.head).linear().col(2);
    const Eigen::Vector3d b = kin.X_WorldCamera(side, after.torso, after.head).linear().col(2);
    const double left = Deg(std::atan2(b.y(), b.x()) - std::atan2(a.y(), a.x()));
    const double up =
        Deg(std::asin(std::clamp(b.z(), -1.0, 1.0)) - std::asin(std::clamp(a.z(), -1.0, 1.0)));
    std::vector<std::string> words;
    if (std::abs(left) >= 0.5)
      words.push_back(fmt::format("{:.1f} deg {}", std::abs(left), left > 0 ? "left" : "right"));
    if (std::abs(up) >= 0.5)
      words.push_back(fmt::format("{:.1f} deg {}", std::abs(up), up > 0 ? "up" : "down"));
    if (!words.empty()) {
      parts.push_back(fmt::format("the {} eye turns {}",
                                  side == kinematics::Side::kLeft ? "left" : "right",
                                  fmt::join(words, " and ")));
    }
  }
  if (parts.empty()) return "no hand or eye moves more than 2 mm or 0.5 deg";
  return fmt::format("{}", fmt::join(parts, "; "));
}

// The hand markers' pixels in a fresh pair: [marker][eye], none where not found.
using MarkerPixels =
    std::array<std::array<std::optional<Eigen::Vector2d>, 2>, control::kNumMarkers>;

// What the eyes make of a jog: the markers' image motion against the motion the kinematics
// predicts and against the opposite one.
struct EyesVerdict {
  enum class Kind { kNone, kTooSmall, kAgree, kOpposite } kind{Kind::kNone};
  std::string text;
};

// Watches the hand's markers (config.vision.objects[1..5], controller.hand_markers_m on the
// arm controller.arm_side names) before and after each jog.
class MarkerWatch {
 public:
  MarkerWatch(const app::DaemonConfig& config, Eyes* eyes, vision::Pipeline* pipeline)
      : eyes_(eyes), pipeline_(pipeline), intrinsics_(eyes->camera->intrinsics(hal::Eye::kLeft)) {
    for (const auto& m : config.controller.hand_markers_m) {
      markers_.emplace_back(m[0], m[1], m[2]);
    }
    side_ = config.controller.arm_side;
    usable_ = config.vision.objects.size() > control::kNumMarkers &&
              markers_.size() >= control::kNumMarkers;
  }
  bool usable() const { return usable_; }

  // A pair newer than the last one, so taken after the call (it runs while the loop holds).
  MarkerPixels See() {
    MarkerPixels px{};
    for (int fresh = 0; fresh < 2; ++fresh) {  // the first may have been waiting in the camera
      if (eyes_->camera->Grab(&eyes_->frame, 2'000'000'000) != hal::Status::kOk) return px;
    }
    std::array<vision::EyeDetections, 2> seen;
    pipeline_->Detect(eyes_->frame.left, &seen[0]);
    pipeline_->Detect(eyes_->frame.right, &seen[1]);
    for (std::size_t m = 0; m < control::kNumMarkers; ++m) {
      for (std::size_t e = 0; e < 2; ++e) {
        const vision::Detection& d = seen[e].objects[m + 1];
        if (d.found) px[m][e] = Eigen::Vector2d(d.u_px, d.v_px);
      }
    }
    return px;
  }

  EyesVerdict Judge(const kinematics::IcubKinematics& kin, const Posture& before,
                    const Posture& after, const Posture& opposite, const MarkerPixels& seen_before,
                    const MarkerPixels& seen_after) const {
    double to_predicted = 0.0, to_opposite = 0.0, separation = 0.0;
    int n = 0;
    for (std::size_t m = 0; m < control::kNumMarkers; ++m) {
      for (int e = 0; e < 2; ++e) {
        const auto& a = seen_before[m][static_cast<std::size_t>(e)];
        const auto& b = seen_after[m][static_cast<std::size_t>(e)];
        Eigen::Vector2d p0, p1, p2;
        if (!a || !b || !Project(kin, before, m, e, &p0) || !Project(kin, after, m, e, &p1) ||
            !Project(kin, opposite, m, e, &p2)) {
          continue;
        }
        const Eigen::Vector2d moved = *b - *a;
        to_predicted += (moved - (p1 - p0)).squaredNorm();
        to_opposite += (moved - (p2 - p0)).squaredNorm();
        separation += (p1 - p2).squaredNorm();
        ++n;
      }
    }
    if (n == 0) return {EyesVerdict::Kind::kNone, "the eyes saw no marker both before and after"};
    const auto rms = [n](double sum) { return std::sqrt(sum / n); };
    const std::string figures = fmt::format(
        "{} marker images: {:.1f} px from the predicted motion, {:.1f} px from the opposite", n,
        rms(to_predicted), rms(to_opposite));
    if (rms(separation) < 3.0) {
      return {
          EyesVerdict::Kind::kTooSmall,
          fmt::format("too small a motion for the eyes to tell ({}; the two differ by {:.1f} px)",
                      figures, rms(separation))};
    }
    if (to_predicted < to_opposite)
      return {EyesVerdict::Kind::kAgree, "the eyes agree (" + figures + ")"};
    return {EyesVerdict::Kind::kOpposite, "the eyes saw it move the other way (" + figures + ")"};
  }

 private:
  bool Project(const kinematics::IcubKinematics& kin, const Posture& p, std::size_t marker, int eye,
               Eigen::Vector2d* uv) const {
    const control::StereoRig rig = control::StereoRig::FromHead(kin, p.torso, p.head, intrinsics_);
    const Eigen::Vector3d p_Root =
        kin.X_RootHand(side_, p.torso, p.arms[static_cast<std::size_t>(side_)]) * markers_[marker];
    return rig.Project(p_Root, eye, uv);
  }

  Eyes* eyes_;
  vision::Pipeline* pipeline_;
  hal::CameraIntrinsics intrinsics_;
  std::vector<Eigen::Vector3d> markers_;
  kinematics::Side side_{kinematics::Side::kRight};
  bool usable_{false};
};

// A line from stdin; "(no answer)" at its end, or once `abandon` is set (the step failed).
std::string ReadAnswer(const std::atomic<bool>& abandon) {
  std::string line;
  while (!abandon) {
    pollfd in{STDIN_FILENO, POLLIN, 0};
    const int ready = ::poll(&in, 1, 100);
    if (ready < 0 && errno != EINTR) break;
    if (ready <= 0) continue;
    char c = 0;
    if (::read(STDIN_FILENO, &c, 1) != 1) break;  // the end of the input
    if (c == '\n') return line;
    line.push_back(c);
  }
  return line.empty() ? "(no answer)" : line;
}

// The joints --jog names, as (group, joint) of the held groups, in the order named ("all":
// every held joint, group by group).
std::vector<std::pair<std::size_t, std::size_t>> JointsToJog(const std::vector<std::string>& names,
                                                             const HoldLoop& loop, Report* report) {
  std::vector<std::pair<std::size_t, std::size_t>> joints;
  std::vector<std::string> known;
  for (std::size_t g = 0; g < loop.size(); ++g) {
    const auto joint_names = loop.group(g).joint_names();
    for (std::size_t j = 0; j < joint_names.size(); ++j) known.push_back(joint_names[j]);
  }
  for (const std::string& name : names) {
    bool found = false;
    for (std::size_t g = 0; g < loop.size(); ++g) {
      const auto joint_names = loop.group(g).joint_names();
      for (std::size_t j = 0; j < joint_names.size(); ++j) {
        if (name == "all" || joint_names[j] == name) {
          joints.emplace_back(g, j);
          found = true;
        }
      }
    }
    if (!found) {
      report->Fail("jog", fmt::format("no held joint '{}' (the held joints: {})", name,
                                      fmt::join(known, ", ")));
    }
  }
  return joints;
}

// The jog's step [rad]: `size` away from the nearer limit, inside the limiter's margin, and for
// an arm joint along a path the workspace guard clears (the other way when not). Fails the step,
// saying why, when neither way has room. A torso or head jog is not checked against the table.
double JogStep(const app::DaemonConfig& config, const kinematics::IcubKinematics& kin,
               HoldLoop& loop, std::size_t g, std::size_t j, double size, Report* report) {
  const hal::JointGroup& group = loop.group(g);
  const std::string name = group.joint_names()[j];
  const hal::JointLimits limits = group.limits()[j];
  const double margin = Rad(config.limits.position_margin_deg);
  const std::vector<double>& at = loop.target(g).position;
  const double start = at[j];
  const std::optional<kinematics::Side> side = ArmSide(group.name());
  control::WorkspaceGuard guard;
  if (side && at.size() == kinematics::kArmJoints) {
    const Posture posture = PostureOf(config, loop, loop.targets());
    guard.Configure(kin, *side, posture.torso, posture.head, config.controller.workspace_guard);
  }
  if (guard.enabled()) {
    if (const control::Clearance c = guard.Check(at); !c.safe) {
      report->Fail("jog", fmt::format("{} at {:.1f} deg: the arm is already too close ({}); "
                                      "move it clear before jogging",
                                      name, Deg(start), control::Describe(c)));
    }
  }
  std::vector<std::string> why;
  const double first = start + size > limits.max_position - margin ? -size : size;
  for (const double step : {first, -first}) {
    const double to = start + step;
    if (to < limits.min_position + margin || to > limits.max_position - margin) {
      why.push_back(fmt::format("{:+.1f} deg leaves its limits [{:.1f}, {:.1f}] less {} deg",
                                Deg(step), Deg(limits.min_position), Deg(limits.max_position),
                                config.limits.position_margin_deg));
      continue;
    }
    if (guard.enabled()) {
      std::vector<double> end = at;
      end[j] = to;
      const control::Clearance c = guard.CheckPath(at, end);
      if (!c.safe) {
        why.push_back(fmt::format("{:+.1f} deg: {}", Deg(step), control::Describe(c)));
        continue;
      }
    }
    return step;
  }
  report->Fail("jog", fmt::format("{} at {:.1f} deg has no room to jog: {}", name, Deg(start),
                                  fmt::join(why, "; ")));
}

void CheckJogs(const app::DaemonConfig& config, const BringupOptions& o, hal::Robot& robot,
               HoldLoop* loop, MarkerWatch* watch, Report* report) {
  const kinematics::IcubKinematics kin = daemon::KinematicsOf(robot);
  for (const auto& [g, j] : JointsToJog(o.jog, *loop, report)) {
    hal::JointGroup& group = loop->group(g);
    const std::string name = group.joint_names()[j];
    const hal::JointLimits limits = group.limits()[j];
    const double speed =
        std::min(Rad(o.jog_speed_deg_s), VelocityCap(config.limits, limits.max_velocity));
    const double start = loop->target(g).position[j];
    const double delta = JogStep(config, kin, *loop, g, j, Rad(o.jog_deg), report);
    const Posture before = PostureOf(config, *loop, loop->targets());
    MarkerPixels seen_before{};
    if (watch != nullptr) seen_before = loop->CycleWhile([&] { return watch->See(); }, "jog");

    std::vector<double> goal = loop->target(g).position;
    goal[j] = start + delta;
    loop->Ramp(g, goal, speed, std::chrono::milliseconds(500), "jog");
    const double moved = loop->reading(g).position[j] - start;
    std::string others;
    double worst_other = 0.0;
    for (std::size_t k = 0; k < loop->size(); ++k) {
      for (std::size_t i = 0; i < loop->reading(k).position.size(); ++i) {
        if (k == g && i == j) continue;
        const double d = std::abs(Deg(loop->reading(k).position[i] - loop->target(k).position[i]));
        if (d > worst_other) {
          worst_other = d;
          others = loop->group(k).joint_names()[i];
        }
      }
    }
    std::vector<hal::JointState> read = loop->targets();
    read[g].position[j] = start + moved;
    const Posture after = PostureOf(config, *loop, read);
    read[g].position[j] = start - moved;  // what the robot did if the reading's sign is wrong
    const Posture opposite = PostureOf(config, *loop, read);
    const std::string expected = ExpectedMotion(kin, before, after);
    EyesVerdict eyes{EyesVerdict::Kind::kNone, "no eyes check (no cameras, colours or markers)"};
    if (watch != nullptr) {
      const MarkerPixels seen_after = loop->CycleWhile([&] { return watch->See(); }, "jog");
      eyes = watch->Judge(kin, before, after, opposite, seen_before, seen_after);
    }
    std::string answer;
    if (o.ask) {
      fmt::print("        {} {:+.1f} deg: {}. Is that what it did? [y/n] ", name, Deg(moved),
                 expected);
      std::fflush(stdout);
      answer = loop->CycleWhile([&] { return ReadAnswer(loop->abandoned()); }, "jog");
    }
    goal[j] = start;
    loop->Ramp(g, goal, speed, std::chrono::milliseconds(300), "jog");

    const std::string what =
        fmt::format("{} {:+.1f} deg at {:.1f} deg/s", name, Deg(delta), Deg(speed));
    const double follow_tolerance = std::max(Rad(0.5), 0.2 * std::abs(delta));
    if (std::abs(moved - delta) > follow_tolerance) {
      report->Fail("jog", fmt::format("{}: the encoder read {:+.2f} deg (a brake, a stop, a board "
                                      "not in position mode, or the wrong axis?)",
                                      what, Deg(moved)));
    }
    if (worst_other > std::max(1.0, o.max_drift_deg)) {
      report->Fail("jog",
                   fmt::format("{}: {} moved {:.2f} deg too (the wrong axis, or a coupling?)", what,
                               others, worst_other));
    }
    if (eyes.kind == EyesVerdict::Kind::kOpposite) {
      report->Fail("jog", fmt::format("{}: the encoder read {:+.2f} deg, but {}: a wrong encoder "
                                      "sign, with a zero that makes the reading look right?",
                                      what, Deg(moved), eyes.text));
    }
    if (o.ask && answer.rfind('y', 0) != 0 && answer.rfind('Y', 0) != 0) {
      report->Fail("jog",
                   fmt::format("{}: the operator answered '{}' to: {}", what, answer, expected));
    }
    report->Pass("jog", fmt::format("{}: read {:+.2f} deg, the others still (at most {:.2f} deg); "
                                    "expected: {}; {}{}",
                                    what, Deg(moved), worst_other, expected, eyes.text,
                                    o.ask ? "; the operator confirmed" : ""));
  }
}

void BringupCheck(const BringupOptions& o) {
  Report report;
  SetLoopPriority(o.rt_priority, "the check");
  app::RegisterBackends();
  app::DaemonConfig config;
  try {
    config = app::LoadDaemonConfig(o.config);
  } catch (const std::exception& e) {
    report.Fail("config", e.what());
  }
  report.Pass("config",
              fmt::format("{}: valid; robot backend '{}', cameras '{}'", o.config.string(),
                          config.robot.backend, config.cameras.backend));
  std::unique_ptr<hal::Robot> robot;
  try {
    robot = hal::Robots().Create(config.robot);
  } catch (const std::exception& e) {
    report.Fail("boards", e.what());
  }
  const hal::ConfigureResult configured = robot->Configure();
  if (configured.status != hal::Status::kOk) report.Fail("boards", configured.message);
  std::string groups;
  for (hal::JointGroup* g : Groups(*robot)) {
    groups +=
        fmt::format("{}{} ({} joints)", groups.empty() ? "" : ", ", g->name(), g->num_joints());
  }
  report.Pass("boards", fmt::format("{} opened: {}{}", config.robot.backend, groups,
                                    configured.message.empty() ? "" : "; " + configured.message));
  ReadUntilFresh(*robot, config.loop.period_s, std::chrono::seconds(1));
  CheckEncoders(*robot, &report);
  CheckLimits(config, *robot, &report);
  HoldLoop loop(
      *robot, config.loop.period_s,
      [&report](const std::string& step, const std::string& fault) { report.Fail(step, fault); });
  CheckHold(o, &loop, &report);
  // From here on the loop holds the groups while each step works beside it.
  std::optional<Eyes> eyes =
      loop.CycleWhile([&] { return CheckCameras(config, o, *robot, &report); }, "cameras");
  std::unique_ptr<vision::Pipeline> pipeline;
  if (eyes) {
    pipeline =
        loop.CycleWhile([&] { return CheckColours(config, eyes->frame, &report); }, "colours");
  } else {
    report.Skip("colours", "no pair");
  }
  if (o.jog.empty()) {
    report.Skip("jog", "no --jog: nothing moved (the joints' directions, docs/bring-up.md)");
  } else {
    std::optional<MarkerWatch> watch;
    if (eyes && pipeline) watch.emplace(config, &*eyes, pipeline.get());
    if (watch && !watch->usable()) watch.reset();
    CheckJogs(config, o, *robot, &loop, watch ? &*watch : nullptr, &report);
  }
  fmt::print("bring-up check passed{}\n",
             o.jog.empty() ? " (the joints' directions: --jog all, docs/bring-up.md)" : "");
}

}  // namespace

void AddBringupVerbs(CLI::App* app) {
  CLI::App* bringup = app->add_subcommand("bringup", "Bring-up of a robot (docs/bring-up.md)");
  bringup->require_subcommand(1);
  auto options = std::make_shared<BringupOptions>();
  CLI::App* check = bringup->add_subcommand(
      "check",
      "The checklist's automatic steps, one PASS/FAIL line each: config, boards, encoders, "
      "limits, hold, cameras, colours, and with --jog the joints' directions (cubreachd must not "
      "be running)");
  check->add_option("--config", options->config, "The daemon config (cubreachd's)")
      ->required()
      ->check(CLI::ExistingFile);
  check->add_option("--hold-s", options->hold_s, "How long to hold the measured posture [s]")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  check
      ->add_option("--max-drift-deg", options->max_drift_deg,
                   "A held joint moving more than this fails [deg]")
      ->check(CLI::Range(0.0, 90.0))
      ->capture_default_str();
  check
      ->add_option("--rt-priority", options->rt_priority,
                   "SCHED_FIFO priority of the check's reads and hold, as cubreachd's loop "
                   "(0: normal)")
      ->check(CLI::Range(0, 99));
  check->add_option("--camera-timeout", options->camera_timeout_s, "Wait this long for a pair [s]")
      ->check(CLI::Range(0.0, 600.0))
      ->capture_default_str();
  check
      ->add_option("--jog", options->jog,
                   "Move these joints one at a time, slowly, and back (comma-separated names, "
                   "or all): the encoder must follow, and the eyes check the direction")
      ->delimiter(',');
  check->add_option("--jog-deg", options->jog_deg, "How far each jog goes [deg]")
      ->check(CLI::Range(0.5, 20.0))
      ->capture_default_str();
  check->add_option("--jog-speed", options->jog_speed_deg_s, "How fast it goes [deg/s]")
      ->check(CLI::Range(0.1, 20.0))
      ->capture_default_str();
  check->add_flag("--ask", options->ask,
                  "After each jog, wait for the operator's y/n: did the robot do what is printed?");
  check->callback([options] { BringupCheck(*options); });
}

}  // namespace cubreach::cli
