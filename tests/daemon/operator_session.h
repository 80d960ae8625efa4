#pragma once

/// @file
/// An operator's session with cubreachd through its control socket: hold, babble, train, track
/// and reach, as the vcan tests drive the daemon on the simulator's boards under user-mode Linux
/// (sim_vcan_test.cc on config/icub-sim-vcan.yaml, icub_config_vcan_test.cc on
/// config/icub.yaml). There the whole guest is one emulated CPU; when the host is loaded it can
/// stall for 100 ms and more, the boards then look silent and the daemon faults, as it should.
/// Each such fault is counted and printed, and the arm held again; the test bounds the count.

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/control_socket.h"
#include "control/dataset.h"
#include "tests/support/process.h"

namespace cubreach::daemon {

inline bool WaitFor(std::chrono::milliseconds limit, const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

/// `text` with each `from` replaced once by its `to`; a `from` that `what` (a file's name) does
/// not have fails the test.
inline std::string Edited(std::string text,
                          const std::vector<std::pair<std::string, std::string>>& edits,
                          const std::string& what) {
  for (const auto& [from, to] : edits) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << what << " has no '" << from << "'";
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  return text;
}

/// `text` with every `from` replaced by `to`.
inline std::string ReplacedEverywhere(std::string text, const std::string& from,
                                      const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos;
       at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

/// Each stall fault is retried, a bounded number of times per step; all together, more than
/// this many in one session is no passing stall but a daemon or a guest that cannot keep its
/// boards heard.
inline constexpr int kStallFaultBudget = 8;

class OperatorSession {
 public:
  /// `sim` is the `cubreach sim --can` process: its SIGUSR1 takes the ball aside, SIGUSR2 puts
  /// it back (the operator's hands).
  OperatorSession(std::filesystem::path socket, test_support::Process* sim)
      : socket_(std::move(socket)), sim_(sim) {}

  // Patient: no reply time is claimed here. In the guest the socket's thread runs at normal
  // priority on one CPU beside the SCHED_FIFO loop and the simulator, and a loaded host once
  // held a reply past 2 s.
  nlohmann::json Ask(const std::string& command, int timeout_ms = 10000) const {
    return nlohmann::json::parse(
        SendRequest(socket_, R"({"id":1,"command":")" + command + R"("})", timeout_ms));
  }
  /// The daemon's status, kept as status().
  const nlohmann::json& Status() {
    status_ = Ask("status")["result"];
    return status_;
  }
  const nlohmann::json& status() const { return status_; }
  int stall_faults() const { return stall_faults_; }

  /// Waits for the daemon's socket and for `groups` joint groups, all enabled. Its start locks
  /// its memory (mlockall): in the guest, on a host busy with two compilers, the first cycle
  /// came only after more than a minute once.
  bool WaitUntilEnabled(std::size_t groups, std::chrono::seconds limit) {
    return WaitFor(limit, [&] {
      try {
        Status();
      } catch (const std::exception&) {
        return false;  // not listening yet
      }
      if (status_["groups"].size() != groups) return false;
      for (const nlohmann::json& g : status_["groups"]) {
        if (!g["enabled"].get<bool>()) return false;
      }
      return true;
    });
  }

  /// Holds the arm straight through the socket, until the daemon takes it (hold leaves FAULT
  /// only once its cause has gone). A `cubreach ctl` process would take seconds to start in
  /// the guest, and babbling or reaching lose them each time.
  bool Hold() {
    nlohmann::json reply;
    const bool held = WaitFor(std::chrono::seconds(10), [&] {
      reply = Ask("hold");
      return reply["ok"].get<bool>();
    });
    EXPECT_TRUE(held) << reply.dump();
    return held;
  }

  /// Counts the fault that stopped `during`, prints it, and holds the arm again.
  bool FaultThenHold(const std::string& during) {
    ++stall_faults_;
    std::printf("fault while %s: %s\n", during.c_str(), status_["fault"].dump().c_str());
    return Hold();
  }

  /// Holds, and checks the arm is still held half a second later; a stall fault in between is
  /// counted and the arm held again (at most 5 times).
  bool HoldSteadily() {
    for (int attempt = 0; attempt < 6; ++attempt) {
      if (!Hold()) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      if (Status()["state"] != "FAULT") return status_["state"] == "HOLD";
      ++stall_faults_;
      std::printf("fault while holding: %s\n", status_["fault"].dump().c_str());
    }
    return false;
  }

  /// Asks `command` (a whole request line) and waits up to `limit` for the daemon to leave
  /// `running`; false (the fault counted and the arm held) on a fault.
  bool Run(const std::string& command, const std::string& running, std::chrono::seconds limit) {
    const nlohmann::json reply = nlohmann::json::parse(SendRequest(socket_, command, 5000));
    Status();
    if (!reply["ok"].get<bool>()) {
      EXPECT_EQ(status_["state"], "FAULT") << "refused: " << reply.dump() << status_.dump();
      if (status_["state"] == "FAULT") (void)FaultThenHold(running);
      return false;
    }
    WaitFor(limit, [&] { return Status()["state"] != running; });
    if (status_["state"] == "FAULT") {
      (void)FaultThenHold(running);
      return false;
    }
    return true;
  }

  /// The operator's hands: `signal` to the simulator; true when it says `said` once more.
  bool MoveBall(int signal, const std::string& said) {
    const auto count = [&] {
      std::size_t n = 0;
      const std::string out = sim_->out();
      for (std::size_t at = out.find(said); at != std::string::npos; at = out.find(said, at + 1))
        ++n;
      return n;
    };
    const std::size_t before = count();
    sim_->Signal(signal);
    return WaitFor(std::chrono::seconds(10), [&] { return count() > before; });
  }

  /// Babbles until 90 % of `poses` are in the dataset (a stall fault on the way: babble the
  /// rest); returns the poses the dataset has.
  int Babble(int poses) {
    int have = 0;
    for (int attempt = 0; attempt < 12 && have < poses * 9 / 10; ++attempt) {
      (void)Run(R"({"id":2,"command":"babble","poses":)" + std::to_string(poses - have) + "}",
                "BABBLING", std::chrono::seconds(3 * poses));
      EXPECT_NE(status_["state"], "BABBLING") << "babbling " << poses << " poses took too long";
      // The last captures reach the file within the main thread's next round.
      WaitFor(std::chrono::seconds(5), [&] {
        Status();
        return status_["activity"]["dataset"]["captures_written"] ==
               status_["activity"]["dataset"]["babbling"]["captures"];
      });
      have = status_["activity"]["dataset"]["poses"];
    }
    return have;
  }

  /// Trains on the dataset (three attempts); true once the daemon is READY.
  bool Train() {
    bool trained = false;
    for (int attempt = 0; attempt < 3 && !trained; ++attempt) {
      trained = Run(R"({"id":3,"command":"train"})", "TRAINING", std::chrono::seconds(300));
    }
    return trained && status_["state"] == "READY";
  }

  /// Waits (30 s at most, a FAULT ends it) for the track to centre and triangulate the ball.
  bool CentredWhileTracking() {
    return WaitFor(std::chrono::seconds(30),
                   [&] {
                     Status();
                     return status_["state"] == "FAULT" ||
                            (status_["activity"]["phase"] == "done" &&
                             status_["activity"]["ball"].is_object());
                   }) &&
           status_["state"] == "TRACKING";
  }

  /// Tracks until the ball is centred and triangulated (a stall fault: hold and track again).
  bool Track() {
    for (int attempt = 0; attempt < 4; ++attempt) {
      if (Ask("track")["ok"].get<bool>() && CentredWhileTracking()) return true;
      if (Status()["state"] != "FAULT") break;
      if (!FaultThenHold("tracking")) break;
    }
    return false;
  }

  /// Tracks until the arm stands at the centre of `config`'s babbling box (the servo's start,
  /// clear of the ball's place), within 1 degree.
  bool TrackToBoxCentre(const app::DaemonConfig& config) {
    EXPECT_EQ(config.controller.arm_box_min_deg.size(), 6u);
    const auto at_box_centre = [&] {
      Status();
      if (!status_["activity"]["arm_deg"].is_array()) return false;
      for (std::size_t j = 0; j < 6; ++j) {
        const double centre =
            0.5 * (config.controller.arm_box_min_deg[j] + config.controller.arm_box_max_deg[j]);
        if (std::abs(status_["activity"]["arm_deg"][j].get<double>() - centre) > 1.0) return false;
      }
      return true;
    };
    for (int attempt = 0; attempt < 4; ++attempt) {
      if (Ask("track")["ok"].get<bool>() && WaitFor(std::chrono::seconds(30), at_box_centre))
        return true;
      if (status_["state"] == "FAULT" && !FaultThenHold("tracking")) break;
    }
    return false;
  }

  /// Reaches until a reach succeeds (at most `max_reaches`: each one's frames adapt the model
  /// online), tracking the ball before each but the first when `centred`; returns the last
  /// reach's outcome and sets `reaches`.
  std::string ReachUntilSuccess(int max_reaches, bool centred, int* reaches) {
    std::string how;
    *reaches = 0;
    for (int attempt = 0; attempt < 2 * max_reaches && *reaches < max_reaches && how != "succeeded";
         ++attempt) {
      if ((attempt > 0 || !centred) && !Track()) {
        ADD_FAILURE() << "no track before reach " << *reaches + 1 << ": " << status_.dump();
        break;
      }
      if (!Run(R"({"id":4,"command":"reach"})", "REACHING", std::chrono::seconds(60))) continue;
      ++*reaches;
      EXPECT_EQ(status_["state"], "HOLD") << status_.dump();
      how = status_["activity"]["last_reach"];
      std::printf("reach %d %s (%s): error %.2f px after %.2f s, %d servo steps\n", *reaches,
                  how.c_str(), status_["activity"]["servo"]["status"].get<std::string>().c_str(),
                  status_["activity"]["servo"]["error_px"].get<double>(),
                  status_["activity"]["servo"]["elapsed_s"].get<double>(),
                  status_["activity"]["servo"]["steps"].get<int>());
    }
    return how;
  }

 private:
  std::filesystem::path socket_;
  test_support::Process* sim_;
  nlohmann::json status_;
  int stall_faults_{0};
};

/// With the ball aside (MoveBall(SIGUSR1, ...)): babbles `poses`, trains, takes the arm to the
/// servo's start, puts the ball back, and reaches it until a reach succeeds (at most three), as
/// an operator would on the robot. The daemon runs `config`; its dataset is `dataset`.
inline void BabbleTrainAndReach(OperatorSession& session, const std::filesystem::path& config,
                                const std::filesystem::path& dataset, int poses,
                                const test_support::Process& daemon) {
  ASSERT_TRUE(session.Hold()) << session.status().dump() << daemon.err();
  const auto babble_started = std::chrono::steady_clock::now();
  const int babbled = session.Babble(poses);
  const double babble_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - babble_started).count();
  std::printf("babbled %d poses through the boards in %.0f s\n", babbled, babble_s);
  ASSERT_GE(babbled, poses * 9 / 10) << session.status().dump() << daemon.err();
  EXPECT_EQ(control::LoadBabblingDataset(dataset).num_poses(), babbled);

  ASSERT_TRUE(session.Train()) << session.status().dump() << daemon.err();
  std::printf("trained: held-out RMSE %.2f px\n",
              session.status()["activity"]["model"]["worst_check_rmse_px"].get<double>());

  // The ball back once `track` has taken the arm from the last babbling pose to the servo's
  // start; the gaze searches meanwhile and finds it.
  app::RegisterBackends();
  ASSERT_TRUE(session.TrackToBoxCentre(app::LoadDaemonConfig(config)))
      << session.status().dump() << daemon.err();
  ASSERT_TRUE(session.MoveBall(SIGUSR2, "ball back: ")) << "the simulator put no ball back";
  const bool centred = session.CentredWhileTracking();
  if (!centred && session.status()["state"] == "FAULT") (void)session.FaultThenHold("tracking");

  // With the palm located from the other markers for training, the first reach arrived, here
  // and on the in-process simulator.
  int reaches = 0;
  EXPECT_EQ(session.ReachUntilSuccess(3, centred, &reaches), "succeeded")
      << session.status().dump();
  ::testing::Test::RecordProperty("reaches_to_success", std::to_string(reaches));
}

}  // namespace cubreach::daemon
