// The JSON of `status` and of DaemonCycle's replies as `cubreach ctl` and the tools read
// them: pinned byte for byte, so that moving the encoding out of the cycle
// (apps/cubreachd/status_json.h) changes nothing on the wire.

#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "apps/cubreachd/status_json.h"

namespace cubreach::daemon {
namespace {

// A status with every part filled: a latched fault, transitions, two groups, the tunables
// and the controller's status.
DaemonStatus FullStatus() {
  DaemonStatus s;
  s.running = true;
  s.cycle = 5030;
  s.state = SupervisorState::kFault;
  s.fault.cause = control::FaultCause::kJointFault;
  s.fault.cycle = 5021;
  s.fault.time_ns = 123456789;
  s.fault.previous_cycle_ns = 123455789;
  std::strncpy(s.fault.description.data(), "right_arm joint 3: silent, bus-off",
               s.fault.description.size() - 1);
  s.last_fault = s.fault;
  s.safe_state = control::SafeStateAction::kHold;
  s.tunables.safety.overrun_streak = 5;
  s.tunables.limits.max_velocity_deg_s = 20.0;
  s.tunables.controller.servo.gain_end_per_s = 6.0;
  s.tunables.controller.retarget_m = 0.03;
  s.tunables_generation = 1;
  s.tunables_cycle = 4210;
  s.overrun_run = 2;
  s.transitions[0] = {SupervisorState::kHold, SupervisorState::kFault, Trigger::kFault,
                      control::FaultCause::kJointFault, 5021};
  s.transitions[1] = {SupervisorState::kIdle, SupervisorState::kHold, Trigger::kHold,
                      control::FaultCause::kNone, 1656};
  s.num_recent_transitions = 2;
  s.num_transitions = 2;
  std::strncpy(s.groups[0].name.data(), "head", s.groups[0].name.size() - 1);
  s.groups[0].mode = hal::ControlMode::kPosition;
  s.groups[0].enabled = true;
  s.groups[0].lifecycle = hal::Lifecycle::kActive;
  std::strncpy(s.groups[1].name.data(), "right_arm", s.groups[1].name.size() - 1);
  s.groups[1].faults = hal::kFaultSilent | hal::kFaultBusOff;
  s.groups[1].mode = hal::ControlMode::kPosition;
  s.groups[1].last_command = hal::Status::kBusy;
  s.groups[1].enabled = true;
  s.groups[1].lifecycle = hal::Lifecycle::kError;
  s.num_groups = 2;
  s.has_activities = true;
  s.controller.mode = control::Mode::kReach;
  s.controller.phase = control::Phase::kServoing;
  s.controller.servo = control::ServoStatus::kRunning;
  s.controller.servo_error_px = 2.5;
  s.controller.servo_rms_px = 1.25;
  s.controller.servo_steps = 42;
  s.controller.servo_elapsed_s = 0.5;
  s.controller.ball_known = true;
  s.controller.p_RootBall = {-0.3, 0.1, 0.05};
  s.controller.ball_spread_m = 0.002;
  s.controller.ball_frames = 10;
  s.controller.markers_seen = 0b10;  // marker 1 only
  s.controller.p_RootMarkers[1] = {0.125, -0.25, 0.5};
  s.controller.frames = 77;
  s.controller.guard_stops = 3;
  s.controller.contacts = 1;
  s.controller.last_contact_joint = 3;
  s.controller.last_contact_error_deg = 12.5;
  s.controller.guard_clearance = {false, control::GuardObstacle::kTable, kinematics::ArmPart::kHand,
                                  0.004, -0.006};
  s.controller.arm[0] = 0.5;
  s.controller.head[2] = -0.25;
  s.vision_age_s = 0.02;
  s.last_reach = ActivityEnd::kReachFailed;
  s.last_reach_cycle = 4000;
  return s;
}

TEST(StatusJson, AStatusWithAFaultAndTheControllersStatusIsEncodedAsBefore) {
  // As the encoding in daemon_cycle.cc made it before it moved (issue 17), with the per-phase
  // timing that came with it ("phases", null before the first complete cycle) and each
  // group's lifecycle (hal/lifecycle.h), the workspace guard's stops and the contacts (issue 18).
  const std::string expected =
      R"({"activity":{"arm_deg":[28.64788975654116,0.0,0.0,0.0,0.0,0.0,0.0],"ball":{"frames":)"
      R"(10,"p_root_m":[-0.3,0.1,0.05],"spread_m":0.002},"contacts":{"count":1,"last":{"err)"
      R"(or_deg":12.5,"joint":3}},"frames":77,"gaze":"idle","head_deg")"
      R"(:[0.0,0.0,-14.32394487827058,0.0,0.0,0.0],"last_reach":"failed","last_reach_cycle":4)"
      R"(000,"markers_root_m":[null,[0.125,-0.25,0.5],null,null,null],"mode":"reach","outcome":"none","phase":"servoing","servo":{"elapsed_s":0.5,"err)"
      R"(or_px":2.5,"rms_px":1.25,"status":"running","steps":42},"vision_age_s":0.02,"workspa)"
      R"x(ce_guard":{"last":"the hand 4 mm from the table (clearance 10 mm)","stops":3}},"cycle")x"
      R"(:5030,"fault":{"cause":"joint fault","cycle":5021,"description":"right_arm joint 3: )"
      R"(silent, bus-off","previous_cycle_ns":123455789,"time_ns":123456789},"groups":[{"enab)"
      R"(led":true,"faults":"none","last_command":"ok","lifecycle":"active","mode":"position")"
      R"(,"name":"head"},{"enabled":true,"faults":"silent, bus-off","last_command":"busy","li)"
      R"(fecycle":"error","mode":"position","name":"right_arm"}],"last_fault":{"cause":"joint fault","cycle":5021,"description":"right)"
      R"(_arm joint 3: silent, bus-off","previous_cycle_ns":123455789,"time_ns":123456789},"n)"
      R"(um_transitions":2,"overrun_run":2,"phases":null,"running":true,"safe_state":"hold",")"
      R"(state":"FAULT")"
      R"(,"stopping":false,"trajectory":{"active":false,"started":0})"
      R"(,"transitions":[{"cause":"fault","cycle":5021,"fault":"joint fault")"
      R"(,"from":"HOLD","to":"FAULT"},{"cause":"hold","cycle":1656,"from":"IDLE","to":"HOLD"})"
      R"(],"tunables":{"controller":{"gaze":{"average_frames":10,"centred_hold_s":0.3,"centre)"
      R"(d_px":1.5,"damping_px":20,"default_range_m":0.5,"eyes_tilt_rest_deg":-10,"eyes_versi)"
      R"(on_rest_deg":0,"gain_per_s":4,"lost_after_s":1,"max_velocity_deg_s":60,"rest_gain_pe)"
      R"(r_s":1,"sphere_centre":true},"max_border_fraction":0.3,"max_fit_rms_px":1.5,"max_mar)"
      R"(ker_border_fraction":0.0,"min_marker_area_px":6,"retarget_hand_clearance_px":15.0,"r)"
      R"(etarget_m":0.03,"retarget_min_fill":0.9,"servo":{"converged_hold_s":0.2,"converged_p)"
      R"(x":0.5,"damping_px":10,"gain_end_per_s":6,"gain_ramp_s":0.5,"gain_start_per_s":1,"li)"
      R"(mit_margin_deg":2,"max_velocity_deg_s":30,"progress_min_fraction":0.03,"progress_win)"
      R"(dow_s":2,"timeout_s":30}},"generation":1,"limits":{"max_velocity_deg_s":20.0,"positi)"
      R"(on_margin_deg":3.0,"velocity_fraction":0.5},"safety":{"max_vision_age_s":0.1,"model_)"
      R"(output_bound":10000.0,"overrun_streak":5,"safe_state":"hold"},"since_cycle":4210}})";
  EXPECT_EQ(StatusToJson(FullStatus()).dump(), expected);
}

TEST(StatusJson, EachKindOfReplyIsEncodedAsTheCycleDidBefore) {
  HandleResult status{.id = 3, .kind = HandleResult::Kind::kStatus};
  status.status = FullStatus();
  EXPECT_EQ(ReplyToJson(status).dump(),
            R"({"id":3,"ok":true,"result":)" + StatusToJson(FullStatus()).dump() + "}");

  // An accepted hold with a note, which one group refused.
  HandleResult hold{.id = 7, .kind = HandleResult::Kind::kDecision};
  hold.status = FullStatus();
  hold.decision = {11, Decision{true, SupervisorState::kHold, "already holding"}, 1656};
  EXPECT_EQ(ReplyToJson(hold).dump(),
            R"({"id":7,"ok":true,"result":{"cycle":1656,"note":"already holding",)"
            R"("posture_refused":[{"group":"right_arm","status":"busy"}],"state":"HOLD"}})");
  // Without either.
  hold.status.groups[1].last_command = hal::Status::kOk;
  hold.decision.decision.reason = "";
  EXPECT_EQ(ReplyToJson(hold).dump(),
            R"({"id":7,"ok":true,"result":{"cycle":1656,"state":"HOLD"}})");
  // A locked group (kUnsupported) refuses nothing.
  hold.status.groups[1].last_command = hal::Status::kUnsupported;
  EXPECT_EQ(ReplyToJson(hold).dump(),
            R"({"id":7,"ok":true,"result":{"cycle":1656,"state":"HOLD"}})");

  HandleResult shutdown{.id = 9, .kind = HandleResult::Kind::kShutdown};
  shutdown.status.safe_state = control::SafeStateAction::kIdle;
  EXPECT_EQ(ReplyToJson(shutdown).dump(),
            R"({"id":9,"ok":true,"result":{"safe_state":"idle","stopping":true}})");

  HandleResult error{.id = 8, .kind = HandleResult::Kind::kError};
  error.error = "idle refused in FAULT: the fault persists";
  EXPECT_EQ(ReplyToJson(error).dump(),
            R"({"error":"idle refused in FAULT: the fault persists","id":8,"ok":false})");
}

}  // namespace
}  // namespace cubreach::daemon
