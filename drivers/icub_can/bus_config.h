#pragma once

/// @file
/// Configuration of one CAN bus of iCub motor boards: which joint of which group is which
/// (board address, axis), each joint's encoder factor and zero (the `Encoder` and `Zeros`
/// values of the robot's .ini files), limits, PID gains sent at open, the broadcast policy and
/// the rates. The same file drives the host (`can` backend) and the virtual boards, so both
/// sides agree on the mapping by construction.

#include <cstdint>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "drivers/icub_can/codec.h"

namespace cubreach::icub_can {

/// Position-PID gains, sent as SET_P/D/I/ILIM_GAIN, SET_OFFSET, SET_SCALE, SET_TLIM and
/// SET_POS_STICTION_PARAMS at open (the MC4 firmware refuses to leave idle before all seven
/// gains have arrived).
struct PidGains {
  std::int16_t kp{32000};
  std::int16_t kd{50};
  std::int16_t ki{0};
  std::int16_t integral_limit{1333};
  std::int16_t offset{0};
  std::int16_t scale{13};
  std::int16_t output_limit{1333};
  std::int16_t stiction_up{0};
  std::int16_t stiction_down{0};
};

/// One joint: where it is on the bus and how its encoder maps to degrees.
struct JointConfig {
  std::string name{};
  int board{1};            ///< CAN address 1..14
  int axis{0};             ///< 0 or 1 on that address
  double encoder{11.375};  ///< ticks per degree, signed (`Encoder`)
  double zero_deg{0.0};    ///< `Zeros`: ticks = (deg + zero) · encoder
  double min_deg{-90.0};
  double max_deg{90.0};
  double max_velocity_deg_s{60.0};
  double reference_speed_deg_s{10.0};  ///< POSITION_MOVE speed until SetReferenceVelocities
  std::int32_t current_limit{485};     ///< SET_CURRENT_LIMIT, board units
  PidGains pid{};
};

struct GroupConfig {
  std::vector<JointConfig> joints{};
};

/// Which periodic messages the boards send (SET_BCAST_POLICY), as the `[CAN] broadcast_*` keys.
struct BroadcastConfig {
  bool position{true};
  bool pid_val{false};
  bool status{true};
  bool current{false};
  bool overflow{true};
  bool print{false};
  bool velocity{false};
  bool pid_error{false};
  bool additional_status{false};
  /// The SET_BCAST_POLICY mask.
  std::uint32_t Mask() const;
  /// Periodic types enabled, besides STATUS (which is sent on change and every 5 s).
  int periodic_types() const;
};

enum class BoardType { kMc4, kBll };

struct BoardConfig {
  int address{1};
  BoardType type{BoardType::kMc4};
};

struct BusConfig {
  std::string interface { "can0" };
  std::map<std::string, GroupConfig> groups{};
  /// Board types by address; an address not listed is an MC4 (broadcasts every 5 ms).
  std::vector<BoardConfig> boards{};
  BroadcastConfig broadcast{};
  /// Set-points go out once per this period (latest value wins), whatever the loop rate.
  double command_period_s{0.005};
  /// A board whose POSITION broadcasts stop for more than this many of its periods faults.
  int silence_periods{3};
  /// Start-up refuses a config whose worst-case traffic exceeds this share of the bus.
  double max_bus_load{0.70};
  double reply_timeout_s{0.3};   ///< GET_* replies at open (the driver's CanTimeout)
  double status_timeout_s{0.1};  ///< control-mode changes confirmed by STATUS (10 × 10 ms)
  int velocity_shift{8};         ///< `[VELOCITY] Shifts`
  int velocity_timeout_ms{100};  ///< `[VELOCITY] Timeout`
  bool position_move_every_cycle{false};  ///< else POSITION_MOVE only when the target changes
  int tx_queue_frames{256};
  int communication_fault_cycles{10};  ///< command cycles in a row with undelivered frames
  std::string record{};                ///< when set, all traffic is recorded to this candump log
};

/// Options of the `can` robot backend: one or more buses (the iCub has one per limb).
struct CanBackendOptions {
  std::vector<BusConfig> buses{};
  /// Before the control loop's first cycle, cubreachd waits at most this long for every
  /// board to be heard afresh (CanRobot::WaitForBoards) [s].
  double startup_timeout_s{2.0};
};

/// Options of the `replay` backend: the buses as recorded, and the log to play.
struct ReplayBackendOptions {
  std::string log{};
  double rate{1.0};
  bool loop{false};
  std::vector<BusConfig> buses{};
};

// ---- Units. -----------------------------------------------------------------------------------

inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;
inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;

/// rad → ticks with YARP's ControlBoardHelper rule, rounded and saturated to int32.
std::int32_t RadiansToTicks(double rad, const JointConfig& joint);
double TicksToRadians(double ticks, const JointConfig& joint);
/// Velocities have no offset: ticks/s = deg/s · encoder.
double RadPerSecondToTicksPerSecond(double rad_s, const JointConfig& joint);
double TicksPerSecondToRadPerSecond(double ticks_s, const JointConfig& joint);
/// The joint's limits in ticks, ordered (a negative encoder factor swaps them).
std::pair<std::int32_t, std::int32_t> LimitTicks(const JointConfig& joint);

/// Broadcast period of a board [s]: CAN_SYNCHRO_STEPS ms (5 on MC4, 4 on 2BLL).
double BroadcastPeriod(const BusConfig& bus, int address);
/// Addresses that carry at least one configured joint, ascending.
std::vector<int> UsedAddresses(const BusConfig& bus);

}  // namespace cubreach::icub_can

namespace cubreach::config {
template <>
struct EnumNames<icub_can::BoardType> {
  static constexpr std::array<std::pair<icub_can::BoardType, std::string_view>, 2> kNames{{
      {icub_can::BoardType::kMc4, "mc4"},
      {icub_can::BoardType::kBll, "bll"},
  }};
};
template <>
struct Schema<icub_can::PidGains> {
  static void Describe(Fields<icub_can::PidGains>* f);
};
template <>
struct Schema<icub_can::JointConfig> {
  static void Describe(Fields<icub_can::JointConfig>* f);
};
template <>
struct Schema<icub_can::GroupConfig> {
  static void Describe(Fields<icub_can::GroupConfig>* f);
};
template <>
struct Schema<icub_can::BroadcastConfig> {
  static void Describe(Fields<icub_can::BroadcastConfig>* f);
};
template <>
struct Schema<icub_can::BoardConfig> {
  static void Describe(Fields<icub_can::BoardConfig>* f);
};
template <>
struct Schema<icub_can::BusConfig> {
  static void Describe(Fields<icub_can::BusConfig>* f);
};
template <>
struct Schema<icub_can::CanBackendOptions> {
  static void Describe(Fields<icub_can::CanBackendOptions>* f);
};
template <>
struct Schema<icub_can::ReplayBackendOptions> {
  static void Describe(Fields<icub_can::ReplayBackendOptions>* f);
};
}  // namespace cubreach::config
