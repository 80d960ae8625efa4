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
//
// Exit 0 when nothing failed, 1 at the first failure (later steps that depend on it are not
// run), 2 for a bad command line.

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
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
#include "apps/cubreach/verbs.h"
#include "hal/backend_registry.h"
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
};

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

// Reads every group, as a loop's cycles would, until none reports a fault or `limit` passes:
// the broadcasts queued since Configure are read oldest first, and a pause of this process
// longer than a board's silence bound reads as a silent board until the queue is drained.
void ReadUntilFresh(hal::Robot& robot, double period_s, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    robot.Step(static_cast<std::int64_t>(period_s * 1e9));
    std::this_thread::sleep_for(std::chrono::duration<double>(period_s));
    hal::FaultMask faults = hal::kNoFault;
    for (hal::JointGroup* group : Groups(robot)) faults |= ReadGroup(*group).any_fault();
    if (faults == hal::kNoFault) return;
  }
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
    for (const hal::JointLimits& l : group->limits())
      fastest = std::max(fastest, Deg(l.max_velocity));
    double cap = fastest * config.limits.velocity_fraction;
    if (config.limits.max_velocity_deg_s > 0.0)
      cap = std::min(cap, config.limits.max_velocity_deg_s);
    caps += fmt::format("{}{} {:.0f} deg/s", caps.empty() ? "" : ", ", group->name(), cap);
  }
  report->Pass("limits", fmt::format("set-points {} deg inside the joint limits, at most {}",
                                     config.limits.position_margin_deg, caps));
}

void CheckHold(const app::DaemonConfig& config, const BringupOptions& o, hal::Robot& robot,
               Report* report) {
  std::vector<hal::JointGroup*> held;
  std::vector<hal::JointState> start;
  for (hal::JointGroup* group : Groups(robot)) {
    if (!group->SupportsMode(hal::ControlMode::kPosition)) continue;  // a locked torso
    hal::Status status = group->Enable();
    for (int i = 0; i < 200 && status == hal::Status::kBusy; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      status = group->Enable();
    }
    if (status == hal::Status::kUnsupported) continue;
    if (status != hal::Status::kOk) {
      report->Fail(
          "hold", fmt::format("{} could not be enabled: {}", group->name(), hal::ToString(status)));
    }
    (void)group->Activate();
    const hal::JointState state = ReadGroup(*group);
    if (group->SetControlMode(hal::ControlMode::kPosition) != hal::Status::kOk ||
        group->WritePositions(state.position) != hal::Status::kOk) {
      report->Fail("hold",
                   fmt::format("{} refused position mode at its measured posture", group->name()));
    }
    held.push_back(group);
    start.push_back(state);
  }
  const auto period = std::chrono::duration<double>(config.loop.period_s);
  // An arm idle until now may be sagging when the hold begins: the drift counts from a quarter
  // of a second on, once the boards have taken it.
  const auto begin = std::chrono::steady_clock::now();
  const auto settled = begin + std::chrono::milliseconds(250);
  const auto end = settled + std::chrono::duration<double>(o.hold_s);
  double drift = 0.0;
  std::string worst;
  // A fault that clears at the next reads (this process held up past a board's silence bound)
  // is counted; one that lasts 50 ms fails.
  int passing_faults = 0;
  bool faulted = false;
  auto faulted_since = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() < end) {
    for (std::size_t g = 0; g < held.size(); ++g) {
      (void)held[g]->WritePositions(start[g].position);  // as a loop would, every cycle
    }
    robot.Step(static_cast<std::int64_t>(config.loop.period_s * 1e9));
    std::this_thread::sleep_for(period);
    std::string fault;
    for (std::size_t g = 0; g < held.size(); ++g) {
      const hal::JointState now = ReadGroup(*held[g]);
      for (std::size_t j = 0; j < now.position.size(); ++j) {
        if (now.faults[j] != hal::kNoFault && fault.empty()) {
          fault = fmt::format("{} {}: {}", held[g]->name(), held[g]->joint_names()[j],
                              hal::DescribeFaults(now.faults[j]));
        }
        const double d = std::abs(Deg(now.position[j] - start[g].position[j]));
        if (std::chrono::steady_clock::now() > settled && d > drift) {
          drift = d;
          worst = held[g]->joint_names()[j];
        }
      }
    }
    const auto now = std::chrono::steady_clock::now();
    if (fault.empty()) {
      faulted = false;
    } else if (!faulted) {
      faulted = true;
      faulted_since = now;
      ++passing_faults;
    } else if (now - faulted_since > std::chrono::milliseconds(50)) {
      report->Fail("hold", fault + " (for 50 ms)");
    }
  }
  if (drift > o.max_drift_deg) {
    report->Fail("hold", fmt::format("{} moved {:.2f} deg while held (bound {} deg)", worst, drift,
                                     o.max_drift_deg));
  }
  report->Pass(
      "hold",
      fmt::format("{} groups held {} s in position mode, the arm moved at most "
                  "{:.2f} deg{}{}; left held",
                  held.size(), o.hold_s, drift, worst.empty() ? "" : fmt::format(" ({})", worst),
                  passing_faults == 0
                      ? ""
                      : fmt::format("; {} passing fault{} (this process held up)", passing_faults,
                                    passing_faults == 1 ? "" : "s")));
}

// The pair, or none (the step says why).
std::optional<hal::StereoFrame> CheckCameras(const app::DaemonConfig& config,
                                             const BringupOptions& o, hal::Robot& robot,
                                             Report* report) {
  std::unique_ptr<hal::StereoCamera> own;
  hal::StereoCamera* camera = nullptr;
  std::string from = config.cameras.backend;
  if (config.cameras.backend == app::kRobotCameras) {
    camera = robot.cameras();
    from = fmt::format("the {} backend's own", config.robot.backend);
    if (camera == nullptr) {
      report->Skip("cameras", fmt::format("the {} backend has no cameras and the config names none",
                                          config.robot.backend));
      return std::nullopt;
    }
  } else {
    try {
      own = hal::Cameras().Create(config.cameras);
    } catch (const std::exception& e) {
      report->Fail("cameras", e.what());
    }
    camera = own.get();
  }
  hal::StereoFrame frame;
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
  hal::StereoFrame copy = frame;
  copy.left = frame.left.clone();
  copy.right = frame.right.clone();
  return copy;
}

void CheckColours(const app::DaemonConfig& config, const hal::StereoFrame& frame, Report* report) {
  if (config.vision.colors.empty() || config.vision.objects.empty()) {
    report->Skip("colours", "no vision.colors or vision.objects in the config");
    return;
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
}

void BringupCheck(const BringupOptions& o) {
  Report report;
  if (o.rt_priority > 0) {
    sched_param param{};
    param.sched_priority = o.rt_priority;
    if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e != 0) {
      fmt::print(stderr, "warning: SCHED_FIFO {} refused ({}): the check runs at normal priority\n",
                 o.rt_priority, std::strerror(e));
    }
  }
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
  CheckHold(config, o, *robot, &report);
  if (const std::optional<hal::StereoFrame> frame = CheckCameras(config, o, *robot, &report)) {
    CheckColours(config, *frame, &report);
  } else {
    report.Skip("colours", "no pair");
  }
  fmt::print("bring-up check passed (docs/bring-up.md: the joints' directions need a person)\n");
}

}  // namespace

void AddBringupVerbs(CLI::App* app) {
  CLI::App* bringup = app->add_subcommand("bringup", "Bring-up of a robot (docs/bring-up.md)");
  bringup->require_subcommand(1);
  auto options = std::make_shared<BringupOptions>();
  CLI::App* check = bringup->add_subcommand(
      "check",
      "The checklist's automatic steps, one PASS/FAIL line each: config, boards, encoders, "
      "limits, hold, cameras, colours (cubreachd must not be running)");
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
  check->callback([options] { BringupCheck(*options); });
}

}  // namespace cubreach::cli
