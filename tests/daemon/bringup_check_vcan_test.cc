// `cubreach bringup check` against the simulator's virtual boards through real vcan (run
// through tests/vcan/run-in-uml.sh): `cubreach sim --can vcan0,vcan1 --shm NAME` serves the
// boards of config/can/vcan-right-arm-head.yaml and publishes its eyes; the check runs on
// config/icub-sim-vcan.yaml as it is (every step passes), with a board the bus does not have
// (it fails at `boards`, naming it) and with an encoder of the wrong sign (it fails at
// `encoders`, naming the joint, before anything moves).

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "tests/support/build_paths.h"
#include "tests/support/plot_files.h"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace cubreach {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const fs::path kSource{CUBREACH_SOURCE_DIR};

bool WaitFor(std::chrono::milliseconds limit, const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(100ms);
  }
  return done();
}

class BringupCheck : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    dir_ = new fs::path(test_support::FreshTempDir("bringup", "check"));
    ring_ = new std::string("/cubreach-bringup-" + std::to_string(::getpid()));
    std::string out, err;  // the colour database, as the bring-up script makes it
    ASSERT_EQ(test_support::Run({CUBREACH_EXE, "demo", "--colours-only", "--out", dir_->string()},
                                *dir_ / "colours", &out, &err, {}, 180s),
              0)
        << out << err;
    // The bring-up's scenario with its eyes at 15 frames a second (as in sim_vcan_test.cc: one
    // emulated CPU for everything).
    const fs::path scenario = *dir_ / "scenario.yaml";
    std::ofstream(scenario) << test_support::ReadText(kSource /
                                                      "config/scenarios/ball-fixed-on-table.yaml")
                            << "cameras: {width: 320, height: 240, rate_hz: 15, noise_stddev: 0}\n";
    sim_ = new test_support::Process(
        {CUBREACH_EXE, "sim", "--scenario", scenario.string(), "--can", "vcan0,vcan1",
         "--can-config", (kSource / "config/can/vcan-right-arm-head.yaml").string(), "--shm",
         *ring_, "--duration", "900", "--rt-priority", "70", "--wake-ms", "5"},
        *dir_ / "sim");
    ASSERT_TRUE(WaitFor(90s, [] { return sim_->out().find("Ctrl-C stops") != std::string::npos; }))
        << sim_->out() << sim_->err();
  }
  static void TearDownTestSuite() {
    if (sim_ != nullptr) sim_->Signal(SIGINT);
    delete sim_;
    delete ring_;
    delete dir_;
  }

  // config/icub-sim-vcan.yaml with this test's ring and colours, and `edits` (each text found
  // in it replaced).
  static fs::path Config(const std::string& name,
                         const std::vector<std::pair<std::string, std::string>>& edits = {}) {
    std::string text = test_support::ReadText(kSource / "config" / "icub-sim-vcan.yaml");
    std::vector<std::pair<std::string, std::string>> all{
        {"{name: /cubreach-sim}", "{name: " + *ring_ + "}"}};
    all.insert(all.end(), edits.begin(), edits.end());
    for (const auto& [from, to] : all) {
      const std::size_t at = text.find(from);
      EXPECT_NE(at, std::string::npos) << "config/icub-sim-vcan.yaml has no '" << from << "'";
      if (at != std::string::npos) text.replace(at, from.size(), to);
    }
    for (std::size_t at; (at = text.find("runs/sim-vcan/")) != std::string::npos;) {
      text.replace(at, std::string("runs/sim-vcan/").size(), dir_->string() + "/");
    }
    const fs::path file = *dir_ / (name + ".yaml");
    std::ofstream(file) << text;
    return file;
  }

  struct Result {
    int code{-1};
    std::string out, err;
  };
  static Result Check(const fs::path& config, const std::vector<std::string>& more = {}) {
    Result r;
    // SCHED_FIFO below the boards' 70, as the daemon's loop in sim_vcan_test.cc (the guest's
    // root may): one emulated CPU runs the simulator, its renderer and the check.
    std::vector<std::string> argv{CUBREACH_EXE, "bringup",       "check",
                                  "--config",   config.string(), "--camera-timeout",
                                  "20",         "--rt-priority", "60"};
    argv.insert(argv.end(), more.begin(), more.end());
    r.code = test_support::Run(argv, *dir_ / config.stem(), &r.out, &r.err, {}, 180s);
    std::printf("%s", r.out.c_str());
    return r;
  }

  static fs::path* dir_;
  static std::string* ring_;
  static test_support::Process* sim_;
};
fs::path* BringupCheck::dir_ = nullptr;
std::string* BringupCheck::ring_ = nullptr;
test_support::Process* BringupCheck::sim_ = nullptr;

// The jogs without the workspace guard's table: idle until the check holds it, the simulator's
// arm has come to rest on the table (r_elbow 83 deg of the scenario's 95), where the guard
// refuses every arm jog ("the arm is already too close"; bringup_check_test.cc tests the guard's
// refusal).
TEST_F(BringupCheck, EveryStepPassesOnTheSimulatorsBoardsAndEyes) {
  const Result r = Check(Config("good", {{"    table: true\n", "    table: false\n"}}),
                         {"--jog", "r_elbow,neck_yaw"});
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  for (const char* step : {"config", "boards", "encoders", "limits", "hold", "cameras"}) {
    EXPECT_NE(r.out.find(std::string("PASS  ") + step), std::string::npos) << step << "\n" << r.out;
  }
  for (const char* joint : {"r_elbow", "neck_yaw"}) {
    const std::size_t at = r.out.find(std::string("PASS  jog       ") + joint + " +5.0 deg");
    ASSERT_NE(at, std::string::npos) << joint << "\n" << r.out;
    const std::string line = r.out.substr(at, r.out.find('\n', at) - at);
    EXPECT_NE(line.find("the eyes agree"), std::string::npos) << line;
  }
  EXPECT_NE(r.out.find("PASS  colours   the ball in both eyes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("right_arm 7 joints, head 6 joints"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("FAIL"), std::string::npos) << r.out;
}

TEST_F(BringupCheck, ABoardTheBusDoesNotHaveFailsNamingIt) {
  // The config says the wrist yaw is on board 7; the bus has boards 1 to 4.
  const Result r = Check(Config(
      "missing-board", {{"{name: r_wrist_yaw, board: 4,", "{name: r_wrist_yaw, board: 7,"}}));
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("PASS  config"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("FAIL  boards"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("board 7 (axis 0, joint r_wrist_yaw) did not answer GET_FIRMWARE_VERSION"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("hold"), std::string::npos) << "a later step ran:\n" << r.out;
}

TEST_F(BringupCheck, AnEncoderWithTheWrongSignFailsNamingItBeforeAnythingMoves) {
  const Result r =
      Check(Config("wrong-sign", {{"{name: r_elbow, board: 2, axis: 1, encoder: -11.38,",
                                   "{name: r_elbow, board: 2, axis: 1, encoder: 11.38,"}}));
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("PASS  boards"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("FAIL  encoders"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("r_elbow reads"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(a wrong encoder sign or zero?)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("hold"), std::string::npos) << "the arm was driven:\n" << r.out;
}

// The elbow with the other sign and a zero that keeps its reading inside its limits: reading =
// ticks / encoder - zero, so +11.38 with zero -10 reads 190 deg minus the angle that -11.38 with
// zero -180 reads (the scenario starts it at 95 deg). Encoders and hold pass; the jog turns the
// elbow the other way than it reads, and the eyes see the hand go there. Held this way, the
// elbow moved 1.2 deg in the hold (0.1 deg with the right sign; not looked into): the hold's
// bound is not this test's subject.
TEST_F(BringupCheck, AJointThatReadsRightButTurnsTheWrongWayFailsItsJogByTheEyes) {
  const Result r = Check(
      Config("wrong-way", {{"{name: r_elbow, board: 2, axis: 1, encoder: -11.38, zero_deg: -180,",
                            "{name: r_elbow, board: 2, axis: 1, encoder: 11.38, zero_deg: -10,"}}),
      {"--jog", "r_elbow", "--max-drift-deg", "3"});
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("PASS  encoders"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("PASS  hold"), std::string::npos) << r.out;
  // +5 or -5 deg: away from the nearer limit of where the elbow reads.
  EXPECT_NE(r.out.find("FAIL  jog       r_elbow "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" deg at 2.0 deg/s: the encoder read "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("the eyes saw it move the other way"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("a wrong encoder sign"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace cubreach
