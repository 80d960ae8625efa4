#include "sim/simulation.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "hal/backend_registry.h"
#include "sim/recorder.h"
#include "sim/sim_robot.h"
#include "tests/support/build_paths.h"

namespace cubreach::sim {
namespace {

namespace fs = std::filesystem;
constexpr std::int64_t kMs = 1'000'000;

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       fmt::format("cubreach-sim-{}-{}", name, static_cast<long>(::getpid()));
  fs::remove_all(dir);
  return dir;
}

hal::JointGroup& Group(hal::Robot& robot, std::string_view name) {
  hal::JointGroup* g = robot.joint_group(name);
  EXPECT_NE(g, nullptr) << name;
  return *g;
}

TEST(SimBackend, RegistersAndBuildsTheRobotFromAScenarioFile) {
  RegisterBackend();
  ASSERT_TRUE(hal::Robots().Has("sim"));
  const config::Section options{
      YAML::Load(
          fmt::format("{{scenario: {}/config/scenarios/default.yaml}}", CUBREACH_SOURCE_DIR)),
      "test.yaml", "robot.options"};
  std::unique_ptr<hal::Robot> robot = hal::Robots().Create({"sim", options, {}});
  ASSERT_NE(robot, nullptr);
  EXPECT_EQ(robot->backend(), "sim");
  EXPECT_EQ(Group(*robot, "right_arm").num_joints(), 7u);
  EXPECT_EQ(Group(*robot, "head").num_joints(), 6u);
  EXPECT_EQ(Group(*robot, "torso").num_joints(), 3u);
  EXPECT_EQ(robot->joint_group("left_arm"), nullptr);  // not simulated by default
  EXPECT_EQ(Group(*robot, "right_arm").joint_names()[3], "r_elbow");
  EXPECT_EQ(Group(*robot, "head").joint_names()[4], "eyes_version");
  ASSERT_NE(robot->cameras(), nullptr);
  EXPECT_NEAR(robot->cameras()->intrinsics(hal::Eye::kLeft).fx, 257.34, 0.005);
  EXPECT_EQ(robot->now_ns(), 0);
  robot->Step(20 * kMs);
  EXPECT_EQ(robot->now_ns(), 20 * kMs);
  // A bad option is located in the config.
  const config::Section bad{YAML::Load("{scenario: /no/such.yaml}"), "test.yaml", "robot.options"};
  EXPECT_THROW(hal::Robots().Check({"sim", bad, {}}), config::ConfigError);
}

TEST(SimBackend, JointGroupsBehaveLikeMotorBoards) {
  auto sim = std::make_shared<Simulation>(Scenario{}, SimulationOptions{false, 1.0, false, false});
  auto robot = MakeSimRobot(sim);
  hal::JointGroup& arm = Group(*robot, "right_arm");
  hal::JointState state;
  state.Resize(arm.num_joints());
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  std::vector<double> target(state.position.begin(), state.position.end());
  target[3] -= 0.3;  // elbow
  EXPECT_EQ(arm.WritePositions(target), hal::Status::kNotEnabled);
  ASSERT_EQ(arm.Enable(), hal::Status::kOk);
  ASSERT_EQ(arm.SetControlMode(hal::ControlMode::kPosition), hal::Status::kOk);
  EXPECT_EQ(arm.control_mode(), hal::ControlMode::kPosition);
  EXPECT_EQ(arm.WritePositions(std::vector<double>(6, 0.0)), hal::Status::kInvalidArgument);
  std::vector<double> nan = target;
  nan[0] = std::nan("");
  EXPECT_EQ(arm.WritePositions(nan), hal::Status::kInvalidArgument);
  EXPECT_EQ(arm.WriteVelocities(std::vector<double>(7, 0.1)), hal::Status::kUnsupported);
  ASSERT_EQ(arm.SetReferenceVelocities(std::vector<double>(7, 0.6)), hal::Status::kOk);
  ASSERT_EQ(arm.WritePositions(target), hal::Status::kOk);
  robot->Step(200 * kMs);
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  EXPECT_EQ(state.stamp_ns, 200 * kMs);
  EXPECT_LT(state.velocity[3], -0.3);  // moving at the reference speed (0.6 rad/s)
  EXPECT_GT(state.velocity[3], -0.7);
  for (int i = 0; i < 100; ++i) robot->Step(10 * kMs);
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  EXPECT_NEAR(state.position[3], target[3], 1e-5);
  EXPECT_TRUE(static_cast<SimJointGroup&>(arm).motion_done());
  // Velocity mode.
  ASSERT_EQ(arm.SetControlMode(hal::ControlMode::kVelocity), hal::Status::kOk);
  std::vector<double> v(7, 0.0);
  v[0] = -0.2;
  for (int i = 0; i < 20; ++i) {
    ASSERT_EQ(arm.WriteVelocities(v), hal::Status::kOk);
    robot->Step(10 * kMs);
  }
  ASSERT_EQ(arm.Read(&state), hal::Status::kOk);
  EXPECT_NEAR(state.velocity[0], -0.2, 0.01);
  ASSERT_EQ(arm.Disable(), hal::Status::kOk);
  EXPECT_FALSE(arm.enabled());
  EXPECT_EQ(arm.control_mode(), hal::ControlMode::kIdle);

  // The locked torso reads but does not take commands.
  hal::JointGroup& torso = Group(*robot, "torso");
  EXPECT_FALSE(torso.SupportsMode(hal::ControlMode::kPosition));
  EXPECT_TRUE(torso.SupportsMode(hal::ControlMode::kIdle));
  EXPECT_EQ(torso.Enable(), hal::Status::kUnsupported);
  EXPECT_EQ(torso.SetControlMode(hal::ControlMode::kPosition), hal::Status::kUnsupported);
  EXPECT_EQ(torso.SetControlMode(hal::ControlMode::kIdle), hal::Status::kOk);
  hal::JointState ts;
  ts.Resize(3);
  EXPECT_EQ(torso.Read(&ts), hal::Status::kOk);
  EXPECT_EQ(torso.WritePositions(std::vector<double>(3, 0.0)), hal::Status::kNotEnabled);
  hal::JointState wrong;
  wrong.Resize(2);
  EXPECT_EQ(torso.Read(&wrong), hal::Status::kInvalidArgument);
}

TEST(SimBackend, FramesAreStampedWithSimulatedTimeAt30Hz) {
  auto sim = std::make_shared<Simulation>(Scenario{});
  auto robot = MakeSimRobot(sim);
  hal::StereoCamera& cameras = *robot->cameras();
  hal::StereoFrame frame;
  ASSERT_EQ(cameras.Grab(&frame, 0), hal::Status::kOk);  // frame 0, at t = 0
  EXPECT_EQ(frame.sequence, 1u);
  EXPECT_EQ(frame.capture_ns(), 0);
  EXPECT_EQ(frame.left.cols, 320);
  EXPECT_EQ(frame.left.type(), CV_8UC3);
  EXPECT_EQ(cameras.Grab(&frame, 1 * kMs), hal::Status::kTimeout);  // lock-step: no new one
  const std::int64_t period = std::llround(1e9 / 30.0);
  std::uint64_t last = frame.sequence;
  for (int i = 0; i < 100; ++i) {
    robot->Step(10 * kMs);
    if (cameras.Grab(&frame, 0) == hal::Status::kOk) {
      EXPECT_EQ(frame.sequence, last + 1);
      last = frame.sequence;
      const auto k = static_cast<std::int64_t>(frame.sequence - 1);
      EXPECT_GE(frame.left_capture_ns, k * period);
      EXPECT_LT(frame.left_capture_ns, k * period + kMs);
      EXPECT_EQ(frame.left_capture_ns, frame.right_capture_ns);
    }
  }
  EXPECT_EQ(last, 31u);  // 0 … 1 s at 30 Hz
  GroundTruth truth;
  auto* sim_cameras = robot->sim_cameras();
  robot->Step(40 * kMs);
  ASSERT_EQ(sim_cameras->GrabWithTruth(&frame, &truth, 0), hal::Status::kOk);
  EXPECT_EQ(truth.time_ns, frame.capture_ns());
  EXPECT_EQ(truth.markers.size(), 5u);
}

TEST(Simulation, RunsAreBitIdenticalFramesIncluded) {
  auto run = [](std::uint64_t seed) {
    Scenario s;
    s.seed = seed;
    s.cameras.noise_stddev = 3.0;
    auto sim = std::make_shared<Simulation>(s);
    auto robot = MakeSimRobot(sim);
    hal::JointGroup& arm = Group(*robot, "right_arm");
    arm.Enable();
    arm.SetControlMode(hal::ControlMode::kPosition);
    std::vector<double> q{-0.3, 1.2, 0.6, 1.4, -0.2, -0.5, 0.1};
    arm.WritePositions(q);
    std::vector<cv::Mat> images;
    std::vector<double> joints;
    hal::StereoFrame frame;
    hal::JointState st;
    st.Resize(7);
    for (int i = 0; i < 60; ++i) {
      robot->Step(5 * kMs);
      arm.Read(&st);
      joints.insert(joints.end(), st.position.begin(), st.position.end());
      if (robot->cameras()->Grab(&frame, 0) == hal::Status::kOk) {
        images.push_back(frame.left.clone());
        images.push_back(frame.right.clone());
      }
    }
    return std::pair{joints, images};
  };
  const auto a = run(5), b = run(5), c = run(6);
  ASSERT_EQ(a.first.size(), b.first.size());
  EXPECT_EQ(0, std::memcmp(a.first.data(), b.first.data(), a.first.size() * sizeof(double)));
  ASSERT_EQ(a.second.size(), b.second.size());
  ASSERT_GE(a.second.size(), 18u);
  bool any_difference_with_other_seed = false;
  for (std::size_t i = 0; i < a.second.size(); ++i) {
    EXPECT_EQ(cv::norm(a.second[i], b.second[i], cv::NORM_INF), 0.0) << "image " << i;
    any_difference_with_other_seed |= cv::norm(a.second[i], c.second[i], cv::NORM_INF) > 0.0;
  }
  EXPECT_TRUE(any_difference_with_other_seed);  // the noise follows the seed
  EXPECT_EQ(0, std::memcmp(a.first.data(), c.first.data(), a.first.size() * sizeof(double)));
}

TEST(Simulation, ARenderingThreadInLockStepRendersEveryFrameAsInline) {
  // The frames a lock-step run delivers, through the callback (every one, in order).
  auto run = [](bool render_thread) {
    SimulationOptions options;
    options.render_thread = render_thread;
    auto sim = std::make_shared<Simulation>(Scenario{}, options);
    std::vector<std::pair<std::int64_t, cv::Mat>> frames;
    std::mutex mutex;
    sim->SetFrameCallback([&](const hal::StereoFrame& f, const GroundTruth&) {
      std::lock_guard lock(mutex);
      frames.emplace_back(f.capture_ns(), f.left.clone());
    });
    auto robot = MakeSimRobot(sim);
    hal::JointGroup& arm = Group(*robot, "right_arm");
    arm.Enable();
    arm.SetControlMode(hal::ControlMode::kPosition);
    arm.WritePositions(std::vector<double>{-0.3, 1.2, 0.6, 1.4, -0.2, -0.5, 0.1});
    for (int i = 0; i < 100; ++i) robot->Step(10 * kMs);
    robot.reset();
    sim.reset();  // joins the rendering thread once the last frame is delivered
    return frames;
  };
  const auto inline_frames = run(false), threaded = run(true);
  // Frames 1 … 30 (frame 0 came before the callback was set; the thread may have taken it
  // after), each rendered once, in order, each the same image.
  ASSERT_EQ(inline_frames.size(), 30u);
  std::size_t t = threaded.size() > 0 && threaded.front().first == 0 ? 1 : 0;
  ASSERT_EQ(threaded.size() - t, inline_frames.size());
  for (std::size_t i = 0; i < inline_frames.size(); ++i, ++t) {
    EXPECT_EQ(threaded[t].first, inline_frames[i].first) << "frame " << i;
    EXPECT_EQ(cv::norm(threaded[t].second, inline_frames[i].second, cv::NORM_INF), 0.0)
        << "frame " << i;
  }
}

TEST(Simulation, PixelNoiseHasTheConfiguredSpread) {
  Scenario quiet;
  Scenario noisy;
  noisy.cameras.noise_stddev = 4.0;
  Simulation a(quiet), b(noisy);
  hal::StereoFrame fa, fb;
  ASSERT_EQ(a.WaitFrame(0, 0, &fa), hal::Status::kOk);
  ASSERT_EQ(b.WaitFrame(0, 0, &fb), hal::Status::kOk);
  cv::Mat diff;
  fb.left.convertTo(diff, CV_32F);
  cv::Mat base;
  fa.left.convertTo(base, CV_32F);
  diff -= base;
  cv::Scalar mean, stddev;
  cv::meanStdDev(diff.reshape(1), mean, stddev);
  EXPECT_NEAR(mean[0], 0.0, 0.3);  // saturation at 0 and 255 aside
  EXPECT_NEAR(stddev[0], 4.0, 0.5);
}

// Paced: the world steps on its own thread and the joint groups are used from another thread
// (what the virtual CAN boards do).
TEST(Simulation, PacedWorldServesClientsOnOtherThreads) {
  SimulationOptions options;
  options.paced = true;
  options.real_time_factor = 2.0;
  auto sim = std::make_shared<Simulation>(Scenario{}, options);
  auto robot = MakeSimRobot(sim);
  std::atomic<int> frames{0};
  sim->SetFrameCallback([&](const hal::StereoFrame&, const GroundTruth&) { ++frames; });
  sim->Start();
  EXPECT_TRUE(sim->running());
  EXPECT_THROW(sim->world(), std::logic_error);
  std::atomic<bool> reached{false};
  std::thread client([&] {
    hal::JointGroup& head = Group(*robot, "head");
    head.Enable();
    head.SetControlMode(hal::ControlMode::kPosition);
    hal::JointState st;
    st.Resize(6);
    head.Read(&st);
    std::vector<double> target(st.position.begin(), st.position.end());
    target[2] += 0.2;  // neck yaw
    head.WritePositions(target);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < deadline) {
      head.Read(&st);
      if (std::abs(st.position[2] - target[2]) < 1e-3) {
        reached = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  client.join();
  EXPECT_TRUE(reached);
  const std::int64_t t1 = robot->now_ns();
  EXPECT_GT(t1, 0);
  robot->Step(1000 * kMs);  // no effect when paced
  hal::StereoFrame frame;
  EXPECT_EQ(robot->cameras()->Grab(&frame, 5'000 * kMs), hal::Status::kOk);
  const GroundTruth truth = sim->Truth();
  EXPECT_EQ(truth.markers.size(), 5u);
  const Snapshot snap = sim->TakeSnapshot();
  EXPECT_EQ(snap.world.cols, 640);
  sim->Stop();
  EXPECT_FALSE(sim->running());
  EXPECT_GT(frames.load(), 0);
  EXPECT_GE(sim->now_ns(), t1);
}

// The operator's hands (cubreachd's `ball aside|back`, `cubreach sim`'s SIGUSR1/SIGUSR2):
// taken at the next physics step, whichever thread asked; a place inside the table is refused.
TEST(Simulation, TheBallGoesAsideAndBackAtTheNextStepAndNeverIntoTheTable) {
  Scenario scenario;
  scenario.ball.fixed = true;  // as config/scenarios/ball-fixed-on-table.yaml
  auto sim = std::make_shared<Simulation>(scenario, SimulationOptions{.render = false});
  const Eigen::Vector3d home = Simulation::BallHome(scenario);
  ASSERT_TRUE(sim->Advance(10 * kMs));
  EXPECT_LT((sim->Truth().ball.p_World - home).norm(), 1e-3);

  // From the stepping thread itself (lock-step): nothing before the next step.
  const Eigen::Vector3d aside = Simulation::BallAside(scenario);
  EXPECT_EQ(sim->MoveBall(aside, std::chrono::nanoseconds(0)), Simulation::BallMove::kPending);
  EXPECT_LT((sim->Truth().ball.p_World - home).norm(), 1e-3);
  ASSERT_TRUE(sim->Advance(1 * kMs));
  EXPECT_LT((sim->Truth().ball.p_World - aside).norm(), 1e-3);
  EXPECT_EQ(sim->ball_moves(), 1u);

  // From another thread, which waits for the step's verdict.
  const auto move_from_another_thread = [&](const Eigen::Vector3d& to) {
    std::atomic<bool> done{false};
    Simulation::BallMove move = Simulation::BallMove::kPending;
    std::thread mover([&] {
      move = sim->MoveBall(to, std::chrono::seconds(5));
      done = true;
    });
    while (!done) {
      EXPECT_TRUE(sim->Advance(1 * kMs));
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    mover.join();
    return move;
  };
  const Eigen::Vector3d in_table = home - Eigen::Vector3d(0, 0, 2 * scenario.ball.radius);
  EXPECT_EQ(move_from_another_thread(in_table), Simulation::BallMove::kRefused);
  EXPECT_EQ(sim->ball_moves_refused(), 1u);
  EXPECT_LT((sim->Truth().ball.p_World - aside).norm(), 1e-3) << "a refused move leaves it";
  EXPECT_NE(std::string(ToString(Simulation::BallMove::kRefused)).find("overlaps"),
            std::string::npos);

  EXPECT_EQ(move_from_another_thread(home), Simulation::BallMove::kMoved);
  EXPECT_LT((sim->Truth().ball.p_World - home).norm(), 1e-3);
  EXPECT_EQ(sim->ball_moves(), 2u);
}

TEST(Simulation, ABlowUpFaultsTheJointsAndTheCameras) {
  auto sim = std::make_shared<Simulation>(Scenario{});
  auto robot = MakeSimRobot(sim);
  sim->world().SetBodyVelocityForTest("ball", Eigen::Vector3d(0, 0, 1e5));
  EXPECT_FALSE(sim->Advance(10 * kMs));
  EXPECT_FALSE(sim->healthy());
  EXPECT_NE(sim->failure().find("blew up"), std::string::npos);
  hal::JointGroup& arm = Group(*robot, "right_arm");
  hal::JointState st;
  st.Resize(7);
  EXPECT_EQ(arm.Read(&st), hal::Status::kFault);
  EXPECT_NE(st.faults[0] & hal::kFaultDevice, 0u);
  EXPECT_EQ(arm.Enable(), hal::Status::kFault);
  hal::StereoFrame frame;
  frame.sequence = 1;
  EXPECT_EQ(robot->cameras()->Grab(&frame, 10 * kMs), hal::Status::kFault);
}

TEST(Recorder, WritesFramesAndTruthThatReadBack) {
  const fs::path dir = TempDir("record");
  Simulation sim(Scenario{});
  {
    Recorder recorder(dir, sim);
    sim.SetFrameCallback(
        [&](const hal::StereoFrame& f, const GroundTruth& t) { recorder.Record(f, t); });
    sim.Advance(100 * kMs);
    sim.SetFrameCallback(nullptr);
    EXPECT_EQ(recorder.frames(), 3u);  // t = 33, 67, 100 ms (frame 0 came before the recorder)
  }
  EXPECT_TRUE(fs::exists(dir / "meta.json"));
  const cv::Mat left = cv::imread((dir / "frames/000002_left.png").string());
  EXPECT_EQ(left.cols, 320);
  std::ifstream in(dir / "truth.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j["markers"].size(), 5u);
    EXPECT_TRUE(j["ball"]["eyes"][0]["visible"].get<bool>());
    ++lines;
  }
  EXPECT_EQ(lines, 3);
  EXPECT_THROW(Recorder(dir, sim), std::runtime_error);  // never overwrites a recording
  const Snapshot snap = sim.TakeSnapshot();
  const cv::Mat composite = ComposeSnapshot(snap);
  EXPECT_EQ(composite.cols, 640);
  EXPECT_EQ(composite.rows, 480 + 1 + 240);
  WritePngAtomically(dir / "snap.png", composite);
  EXPECT_EQ(cv::imread((dir / "snap.png").string()).rows, 721);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cubreach::sim
