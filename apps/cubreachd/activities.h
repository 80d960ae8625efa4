#pragma once

/// @file
/// Babbling, training, tracking and reaching in cubreachd: the activity state machine that
/// drives the control::Controller (babbling engine, gaze, image servo) through the
/// supervisor's BABBLING, TRAINING, TRACKING and REACHING states. It owns what each thread
/// works on: the loop's state machine here, the model store (model_store.h: the model, the
/// babbling dataset, training and online adaptation) and the vision worker (vision_worker.h:
/// the detections from the stereo cameras).
///
/// Threads: the loop calls Enter, Cycle and Publish (real-time safe: the controller's cycle on
/// the daemon cycle's joint states, its commands carried out by the daemon cycle, its status
/// and telemetry taken through its lock-free exchanges, the store's atomics); the vision
/// thread is the VisionWorker's; one non-real-time thread calls Service (the store's); the
/// socket's thread calls SetReachTarget and Info.

#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "apps/common/daemon_config.h"
#include "apps/cubreachd/model_store.h"
#include "apps/cubreachd/protocol.h"
#include "apps/cubreachd/supervisor.h"
#include "apps/cubreachd/vision_worker.h"
#include "control/babbling/babbler.h"
#include "control/controller.h"
#include "control/gaze/hand_gaze.h"
#include "hal/robot.h"
#include "kinematics/frames.h"
#include "rt/event_log.h"
#include "rt/loop.h"
#include "rt/triple_buffer.h"

namespace cubreach::daemon {

/// How an activity ended in a cycle.
enum class ActivityEnd : std::uint8_t {
  kNone,
  kReachSucceeded,
  kReachFailed,
  kBabblingDone,
  kTrainingDone,
  kTrainingFailed,
};
const char* ToString(ActivityEnd end);

/// The loop's side of the activities, as the daemon cycle uses it (a test may stand in).
class ActivityRunner {
 public:
  virtual ~ActivityRunner() = default;
  /// The supervisor entered `state` in this cycle (any state: leaving an activity stops it).
  /// `babble_poses`: the poses a `babble` asked for (0: the config's). Real-time safe.
  virtual void Enter(SupervisorState state, std::int64_t babble_poses) = 0;
  /// The behaviour of one cycle in BABBLING, TRAINING, TRACKING or REACHING: the controller's
  /// cycle on `inputs` (the arm and the head as the daemon read them this cycle), its
  /// commands for them into `commands` (none while training: the daemon holds the arm), which
  /// the daemon limits and writes. Returns how the activity ended, if it did, as the status
  /// the controller published last cycle says. Real-time safe.
  virtual ActivityEnd Cycle(const rt::CycleInfo& cycle, SupervisorState state,
                            const control::ControllerInputs& inputs,
                            control::ControllerCommands* commands) = 0;
  /// The telemetry phase of a cycle that ran Cycle: how the commands were carried out (the
  /// set-points as limited, the groups' answers). Real-time safe.
  virtual void Publish(const control::ControllerWrite& write) { (void)write; }
  /// The controller's newest telemetry record (features, targets, errors), or null when it
  /// has none (or no longer runs). For the recorder.
  virtual const control::TelemetryRecord* last_record() const { return nullptr; }
  /// The arm's workspace guard, for the arm group's output (not owned); null: none.
  virtual const control::WorkspaceGuard* workspace_guard() const { return nullptr; }
  /// Age of the newest detections the controller has [s]; +∞ when there are none.
  virtual double vision_age_s() const = 0;
  /// The model's outputs the last cycle used (for the fault monitor); empty when none.
  virtual std::span<const double> model_output() const = 0;
  /// The controller's status after the last cycle (for the daemon's status).
  virtual const control::ControllerStatus& controller_status() const = 0;
  virtual bool has_model() const = 0;
  virtual bool has_dataset() const = 0;
  /// What the next REACHING reaches (the socket's thread, before it asks the supervisor to
  /// reach): `request`'s target — the ball, the pose in its file
  /// (apps/cubreachd/reach_target.h), or its point. False, the target unchanged, with
  /// `*error` naming the file, line and key or saying why, when the file cannot be used.
  virtual bool SetReachTarget(const Request& request, std::string* error) = 0;
  /// Before a ball reach (the socket's thread): the servo rolled out on a copy of the model
  /// towards the ball `status` has triangulated, with the servo's `servo` settings
  /// (control/servo/reach_prediction.h). False, with the reason in `*why`, when the model
  /// knows no posture that reaches it; true when it does, or when there is nothing to predict
  /// with (no model or no ball yet, activities.predict_reach off: the reach itself decides).
  virtual bool PredictBallReach(const control::ControllerStatus& status,
                                const control::ServoConfig& servo, std::string* why) {
    (void)status, (void)servo, (void)why;
    return true;
  }
  /// A reload's controller tunables, between two cycles on the loop's thread (already
  /// validated: control::Controller::Validate). Real-time safe. The reloaded `limits` reach the
  /// arm's and the head's commands through the daemon cycle's limiters (one per group).
  virtual void Retune(const control::ControllerTunables& tunables) = 0;
};

/// The kinematics of `robot`: the simulator's own placement and versions for the `sim`
/// backend, the iCub's (IcubKinematics{}) for every other.
kinematics::IcubKinematics KinematicsOf(hal::Robot& robot);

/// The real activities: controller, model, babbling dataset, training and vision thread on a
/// robot's arm, head and cameras. Not copyable.
class Activities final : public ActivityRunner {
 public:
  /// Builds the controller on `robot`'s right arm and head (and torso when it has one),
  /// loads the model (config.model.adapted_file, else config.model.file, the first that
  /// exists: model_source()), opens the babbling dataset
  /// (config.model.dataset, resumed when it exists) and the colour database
  /// (config.vision.colors). `cameras` may be null (no vision: tracking and reaching then
  /// fault on stale vision). Throws std::runtime_error / config::ConfigError saying what is
  /// missing or wrong.
  Activities(const app::DaemonConfig& config, hal::Robot* robot, hal::StereoCamera* cameras,
             rt::EventLog* events);
  /// Stops the vision thread and a training that runs (which then saves nothing), and waits
  /// for both (the model store saves the adapted model).
  ~Activities() override;
  Activities(const Activities&) = delete;
  Activities& operator=(const Activities&) = delete;

  /// Starts and stops the vision thread (idempotent).
  void StartVision() { vision_->Start(); }
  void StopVision() { vision_->Stop(); }
  /// The vision thread's pairs to `sink` too (VisionWorker::SetFrameSink).
  void SetFrameSink(std::shared_ptr<FrameSink> sink) { vision_->SetFrameSink(std::move(sink)); }

  /// The non-real-time duties, called every few tens of milliseconds by one thread: the
  /// model store's (the dataset file, training when TRAINING asks, online adaptation).
  void Service() { store_->Service(); }

  // ActivityRunner (the loop's thread).
  void Enter(SupervisorState state, std::int64_t babble_poses) override;
  ActivityEnd Cycle(const rt::CycleInfo& cycle, SupervisorState state,
                    const control::ControllerInputs& inputs,
                    control::ControllerCommands* commands) override;
  void Publish(const control::ControllerWrite& write) override;
  double vision_age_s() const override;
  std::span<const double> model_output() const override {
    return model_output_valid_ ? std::span<const double>(record_.estimate)
                               : std::span<const double>();
  }
  const control::ControllerStatus& controller_status() const override { return status_; }
  const control::WorkspaceGuard* workspace_guard() const override {
    return &controller_->workspace_guard();
  }
  bool has_model() const override { return store_->has_model(); }
  bool has_dataset() const override { return store_->has_dataset(); }
  bool SetReachTarget(const Request& request, std::string* error) override;
  bool PredictBallReach(const control::ControllerStatus& status, const control::ServoConfig& servo,
                        std::string* why) override;
  void Retune(const control::ControllerTunables& tunables) override {
    controller_->Retune(tunables);
  }

  /// A reload's vision settings (colour database, objects' thresholds, fit method, search
  /// windows), from the reloading thread: the new pipeline is built here (~0.1 s) and the
  /// vision thread takes it before its next frame. Throws config::ConfigError (its key set,
  /// no file) when they cannot be used (an unknown colour, another number of objects, no
  /// vision at start); the running ones stay.
  void RetuneVision(const app::VisionConfig& vision) { vision_->RetuneVision(vision); }
  /// The file the model at start was loaded from; empty when there was none.
  const std::string& model_source() const { return store_->model_source(); }
  /// Whether the daemon started with vision (vision.colors): only then can it be reloaded.
  bool has_vision() const { return !config_.vision.colors.empty(); }

  /// The newest telemetry record (features, targets, errors) of the last cycle, or null
  /// before the first. The loop's thread only (the recorder).
  const control::TelemetryRecord* last_record() const override {
    return has_record_ ? &record_ : nullptr;
  }

  /// Model, dataset, training, cameras and vision figures for `status` (socket thread).
  nlohmann::json Info() const;

 private:
  control::ModeRequest MakeRequest(control::Mode mode);

  app::DaemonConfig config_;
  hal::Robot* robot_;
  hal::StereoCamera* cameras_;
  rt::EventLog* events_;
  std::unique_ptr<control::Controller> controller_;
  // Where the head looks while babbling (babbling.gaze_follows_hand); outlives babbler_.
  std::unique_ptr<control::KinematicHandGaze> hand_gaze_;
  std::unique_ptr<control::Babbler> babbler_;  // null without a babbling dataset
  std::unique_ptr<ModelStore> store_;          // destroyed before the controller it feeds
  std::array<double, 7> servo_start_{};
  hal::CameraIntrinsics intrinsics_;       // the eyes' (the controller's model of both)
  kinematics::IcubKinematics kinematics_;  // the controller's (the root frame's placement)
  std::string last_prediction_;  // the last ball reach's rollout, for Info (socket's thread)

  // The next reach's target: the socket's thread writes it, the loop reads it at REACHING.
  struct ReachGoal {
    enum class Aim : std::uint8_t {
      kBall,
      kPoseFeatures,   // `features`, from the file's image points
      kPosePredicted,  // the loop predicts the features at `joints` with its model
      kPoseShown,      // ... or sees them there first (reach_target.h)
      kPoint,          // `point`, reached as a ball there would be
    };
    Aim aim{Aim::kBall};
    std::array<double, control::kNumModelJoints> joints{};  // [rad]
    std::array<double, control::kNumFeatures> features{};
    std::array<double, 3> point{};  // root frame [m]
  };
  rt::TripleBuffer<ReachGoal> reach_goal_{ReachGoal{}};
  std::string reach_target_text_{"ball"};  // for Info (the socket's thread)

  // The loop's.
  control::ControllerStatus status_{};
  control::TelemetryRecord record_{};
  bool has_record_{false};
  bool cycled_{false};  // the controller ran this cycle: its Publish is due
  bool model_output_valid_{false};
  control::Mode requested_{control::Mode::kIdle};
  std::uint64_t next_id_{1};
  std::uint64_t open_id_{0};  // the babble or reach request whose end is awaited (0: none)
  std::int64_t reach_started_ns_{0};
  std::int64_t contacts_logged_{0};  // babbling's contacts the event log has a line for
  bool unpredictable_pose_{false};   // REACHING's first cycle ends it as failed
  // A shown posture (reach pose with joints_deg): REACHING first holds the arm there, with
  // the head at the fixed pose, and takes the targets from the features seen there.
  enum class Showing : std::uint8_t { kNone, kMoving, kLooking };
  Showing showing_{Showing::kNone};
  std::uint64_t show_id_{0};
  std::uint64_t show_frames_at_settle_{0};
  std::int64_t show_points_at_settle_{0};
  int show_samples_{0};
  std::array<double, control::kNumFeatures> show_sum_{};
  /// REACHING while showing: on to the servo once the posture was seen (kNone when it runs).
  ActivityEnd CycleShowing(const rt::CycleInfo& cycle);
  /// The servo's request to the pose features `features`, from the servo's start.
  void RequestPoseReach(const std::array<double, control::kNumFeatures>& features);

  // The vision thread and what it owns (declared last: stopped before the controller whose
  // exchanges it uses goes).
  std::unique_ptr<VisionWorker> vision_;
};

}  // namespace cubreach::daemon
