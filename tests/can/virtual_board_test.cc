// The emulated board firmware, without any bus: mode rules of control_enable.c, limits
// clipping, the minimum-jerk POSITION_MOVE of trajectory.c, the broadcast slots and STATUS
// policy, the polling replies and the bootloader broadcast.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "drivers/icub_can/virtual_board.h"

namespace cubreach::icub_can {
namespace {

class Capture final : public FrameSink {
 public:
  void Emit(const Frame& frame) override { frames.push_back(frame); }
  std::vector<Message> Decoded() const {
    std::vector<Message> out;
    for (const Frame& f : frames) out.push_back(Decode(f).message);
    return out;
  }
  std::vector<Frame> frames;
};

JointConfig Joint(double min_deg, double max_deg) {
  JointConfig j;
  j.name = "j";
  j.encoder = 100.0;  // 100 ticks per degree, zero at 0
  j.min_deg = min_deg;
  j.max_deg = max_deg;
  return j;
}

class BoardTest : public ::testing::Test {
 protected:
  BoardTest() : joint0_(Joint(-50, 50)), joint1_(Joint(0, 10)), board_(2, BoardType::kMc4, {&joint0_, &joint1_}) {}

  void Send(const Message& m) { board_.Receive(Encode(m), &out_); }
  /// Gains, broadcast policy and the protocol handshake, as the host's open sequence does.
  void Configure(std::uint8_t axis, std::uint32_t mask = 0x35) {
    const AxisAddress a{2, axis};
    Send(SetPGain{a, 100});
    Send(SetDGain{a, 0});
    Send(SetIGain{a, 0});
    Send(SetIlimGain{a, 100});
    Send(SetOffset{a, 0});
    Send(SetScale{a, 4});
    Send(SetTlim{a, 1000});
    Send(SetBcastPolicy{a, mask});
    Send(GetFirmwareVersion{a, 1, 6});
  }
  /// An ideal plant: the joints are where the board wants them.
  void Run(int ticks) {
    for (int i = 0; i < ticks; ++i) {
      board_.Tick({static_cast<std::int32_t>(std::lround(plant_[0])),
                   static_cast<std::int32_t>(std::lround(plant_[1]))},
                  {0, 0}, &out_);
      for (int a = 0; a < 2; ++a) plant_[a] = board_.desired(a);
    }
  }

  JointConfig joint0_, joint1_;
  VirtualBoard board_;
  Capture out_;
  std::array<double, 2> plant_{0, 0};
};

TEST_F(BoardTest, RefusesToPowerUpWithoutGainsOrHandshake) {
  Send(SetControlMode{{2, 0}, mode::kPosition});
  EXPECT_EQ(board_.mode(0), mode::kHwFault) << "PID not set, protocol not acknowledged";
  Send(SetControlMode{{2, 0}, mode::kPosition});
  EXPECT_EQ(board_.mode(0), mode::kHwFault) << "from hwFault only forceIdle leads out";
  Send(SetControlMode{{2, 0}, mode::kIdle});
  EXPECT_EQ(board_.mode(0), mode::kHwFault);
  Send(SetControlMode{{2, 0}, mode::kForceIdle});
  EXPECT_EQ(board_.mode(0), mode::kIdle);
  // Gains but an older host protocol minor than the board's is fine; a newer one is not.
  Configure(0);
  Send(GetFirmwareVersion{{2, 0}, 1, 9});
  EXPECT_FALSE(board_.protocol_acknowledged());
  Send(SetControlMode{{2, 0}, mode::kPosition});
  EXPECT_EQ(board_.mode(0), mode::kHwFault);
  Send(SetControlMode{{2, 0}, mode::kForceIdle});
  Send(GetFirmwareVersion{{2, 0}, 1, 6});
  EXPECT_TRUE(board_.protocol_acknowledged());
  Send(SetControlMode{{2, 0}, mode::kPosition});
  EXPECT_EQ(board_.mode(0), mode::kPosition);
  EXPECT_TRUE(board_.active(0));
  EXPECT_FALSE(board_.active(1));
}

TEST_F(BoardTest, AnswersThePollingCommands) {
  Configure(0);
  Configure(1);
  plant_ = {1234, 500};
  Run(1);
  out_.frames.clear();
  Send(GetEncoderPosition{{2, 1}});
  Send(GetControlMode{{2, 0}});
  Send(GetFirmwareVersion{{2, 0}, 1, 6});
  Send(GetEncoderPosition{{3, 0}});  // another address: silence
  const auto m = out_.Decoded();
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(std::get<EncoderPositionReply>(m[0]).position_ticks, 500);
  EXPECT_EQ(std::get<EncoderPositionReply>(m[0]).from, (AxisAddress{2, 1}));
  EXPECT_EQ(std::get<ControlModeReply>(m[1]).mode, mode::kIdle);
  const auto& v = std::get<FirmwareVersionReply>(m[2]);
  EXPECT_TRUE(v.protocol_ok);
  EXPECT_EQ(v.protocol_major, 1);
  EXPECT_EQ(v.protocol_minor, 6);
  EXPECT_EQ(out_.frames[0].id, 0x020u) << "replies come from the board to the host";
}

TEST_F(BoardTest, PositionMoveFollowsAMinimumJerkProfileAndIsClipped) {
  Configure(0);
  Send(SetControlMode{{2, 0}, mode::kPosition});
  // 2000 ticks at speed 100 (x10 ticks/s = 1000 ticks/s): 100*2000/100 = 2000 ms.
  Send(PositionMove{{2, 0}, 2000, 100});
  std::vector<double> path;
  for (int t = 0; t < 2100; ++t) {
    Run(1);
    path.push_back(plant_[0]);
  }
  EXPECT_NEAR(path[999], 1000.0, 2.0) << "a minimum-jerk move is half-way at half time";
  EXPECT_LT(path[199], 2000 * 0.06) << "and starts slowly (t/T = 0.1 -> 0.86 %)";
  EXPECT_DOUBLE_EQ(path.back(), 2000.0);
  for (std::size_t i = 1; i < path.size(); ++i) ASSERT_GE(path[i], path[i - 1]) << i;
  // Beyond the upper limit (50 deg = 5000 ticks): the set-point is clipped there.
  Send(PositionMove{{2, 0}, 90000, 1000});
  Run(3000);
  EXPECT_DOUBLE_EQ(plant_[0], 5000.0);
  // Below the lower limit set by the host.
  Send(SetMinPosition{{2, 0}, -1000});
  Send(PositionMove{{2, 0}, -4000, 1000});
  Run(3000);
  EXPECT_DOUBLE_EQ(plant_[0], -1000.0);
}

TEST_F(BoardTest, EachModeTakesOnlyItsOwnCommands) {
  Configure(0);
  Send(SetControlMode{{2, 0}, mode::kPosition});
  Send(SetCommandPosition{{2, 0}, 300});
  Run(10);
  EXPECT_DOUBLE_EQ(plant_[0], 0.0) << "SET_COMMAND_POSITION is for direct mode only";
  Send(SetControlMode{{2, 0}, mode::kDirect});
  Send(PositionMove{{2, 0}, 1000, 100});
  Run(10);
  EXPECT_DOUBLE_EQ(plant_[0], 0.0) << "POSITION_MOVE is refused in direct mode";
  Send(SetCommandPosition{{2, 0}, 300});
  Run(1);
  EXPECT_DOUBLE_EQ(plant_[0], 300.0);
  Send(SetCommandPosition{{2, 0}, -7000});
  Run(1);
  EXPECT_DOUBLE_EQ(plant_[0], -5000.0) << "clipped to the lower limit";
  Send(SetControlMode{{2, 0}, mode::kIdle});
  Send(SetCommandPosition{{2, 0}, 100});
  Run(1);
  EXPECT_DOUBLE_EQ(plant_[0], -5000.0) << "idle ignores set-points";
}

TEST_F(BoardTest, VelocityModeRampsAndStopsAfterTheTimeout) {
  Configure(0);
  Send(SetVelTimeout{{2, 0}, 50});
  Send(SetControlMode{{2, 0}, mode::kVelocity});
  // 2^8 * ticks/ms: 512 -> 2 ticks/ms; acceleration 64 -> 0.25 ticks/ms per ms.
  Send(VelocityMove{{2, 0}, 512, 64});
  Run(8);
  EXPECT_NEAR(board_.desired(0) - 0, 0.25 + 0.5 + 0.75 + 1 + 1.25 + 1.5 + 1.75 + 2, 1e-9);
  Run(30);
  const double before = plant_[0];
  Run(1);
  EXPECT_NEAR(plant_[0] - before, 2.0, 1e-9) << "cruising at 2 ticks/ms";
  Run(100);  // no new VELOCITY_MOVE for 50 ms: the reference drops to 0, the ramp follows
  const double stopped = plant_[0];
  Run(10);
  EXPECT_DOUBLE_EQ(plant_[0], stopped);
}

TEST_F(BoardTest, BroadcastsInTheirSlotsAndStatusOnChange) {
  Configure(0, 0x1 | 0x2 | 0x4);  // POSITION, PID_VAL, STATUS
  out_.frames.clear();
  Run(5000);
  int positions = 0, pid = 0, status = 0;
  for (const Frame& f : out_.frames) {
    const Decoded d = Decode(f);
    ASSERT_TRUE(d.ok());
    positions += std::holds_alternative<PositionBroadcast>(d.message);
    pid += std::holds_alternative<PidValBroadcast>(d.message);
    status += std::holds_alternative<StatusBroadcast>(d.message);
  }
  EXPECT_EQ(positions, 1000) << "every 5 ms on an MC4";
  EXPECT_EQ(pid, 1000);
  EXPECT_EQ(status, 1) << "the first, then only on change or after 5 s";
  out_.frames.clear();
  Run(10);
  EXPECT_EQ(out_.frames.size(), 5u) << "2 POSITION + 2 PID_VAL, and the forced STATUS at 5 s";
  out_.frames.clear();
  Send(SetControlMode{{2, 0}, mode::kPosition});
  Run(5);
  bool saw_mode = false;
  for (const Frame& f : out_.frames) {
    const Decoded d = Decode(f);
    if (const auto* s = std::get_if<StatusBroadcast>(&d.message)) {
      saw_mode = s->mode[0] == mode::kPosition;
    }
  }
  EXPECT_TRUE(saw_mode) << "a mode change is announced at the next STATUS slot";
  out_.frames.clear();
  board_.SetFaultFlags(1, axis_fault::kOverCurrent);
  Run(5);
  ASSERT_FALSE(out_.frames.empty());
  bool saw_fault = false;
  for (const Frame& f : out_.frames) {
    const Decoded d = Decode(f);
    if (const auto* s = std::get_if<StatusBroadcast>(&d.message)) {
      saw_fault = s->fault_flags[1] == axis_fault::kOverCurrent && s->mode[1] == mode::kHwFault;
    }
  }
  EXPECT_TRUE(saw_fault);
}

TEST(BoardTiming, TwoBllBroadcastsEveryFourMilliseconds) {
  JointConfig j = Joint(-10, 10);
  VirtualBoard board(7, BoardType::kBll, {&j, nullptr});
  Capture out;
  board.Receive(Encode(SetBcastPolicy{{7, 0}, 0x1}), &out);
  for (int t = 0; t < 400; ++t) board.Tick({0, 0}, {0, 0}, &out);
  EXPECT_EQ(out.frames.size(), 100u);
  EXPECT_EQ(out.frames[0].id, 0x171u);
}

TEST_F(BoardTest, BootloaderBroadcastIdentifiesAndStopsTheBoard) {
  Configure(0);
  Send(SetControlMode{{2, 0}, mode::kPosition});
  ASSERT_TRUE(board_.active(0));
  out_.frames.clear();
  Send(BootloaderQuery{0, 0xF});
  ASSERT_EQ(out_.frames.size(), 1u);
  const auto reply = std::get<BootloaderReply>(Decode(out_.frames[0]).message);
  EXPECT_EQ(reply.from, 2);
  EXPECT_EQ(reply.to, 0);
  EXPECT_EQ(reply.board_type, kBoardType4dc);
  EXPECT_EQ(out_.frames[0].id, 0x720u);
  EXPECT_FALSE(board_.active(0)) << "the MC4 disables its PWM";
  EXPECT_EQ(board_.broadcast_mask(), 0u) << "and clears its broadcast masks";
  out_.frames.clear();
  Run(20);
  EXPECT_TRUE(out_.frames.empty());
  Send(BootloaderQuery{0, 5});  // addressed to another board
  EXPECT_TRUE(out_.frames.empty());
}

TEST_F(BoardTest, StopTrajectoryHoldsWhereTheJointIs) {
  Configure(0);
  Send(SetControlMode{{2, 0}, mode::kPosition});
  Send(PositionMove{{2, 0}, 4000, 100});
  Run(2000);
  const double here = plant_[0];
  EXPECT_GT(here, 1000);
  EXPECT_LT(here, 3000);
  Send(StopTrajectory{{2, 0}});
  Run(2000);
  EXPECT_NEAR(plant_[0], here, 3.0) << "where the joint was measured (it moves ~2 ticks/ms)";
}

}  // namespace
}  // namespace cubreach::icub_can
