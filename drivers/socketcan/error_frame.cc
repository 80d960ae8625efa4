#include "drivers/socketcan/error_frame.h"

#include <linux/can.h>
#include <linux/can/error.h>

#include <fmt/format.h>

namespace cubreach::socketcan {

// The constants above are copies of the kernel's, so that the codec needs no Linux header.
static_assert(kErrorFlag == CAN_ERR_FLAG && kExtendedFlag == CAN_EFF_FLAG &&
              kRemoteFlag == CAN_RTR_FLAG);
static_assert(error_class::kTxTimeout == CAN_ERR_TX_TIMEOUT &&
              error_class::kLostArbitration == CAN_ERR_LOSTARB &&
              error_class::kController == CAN_ERR_CRTL && error_class::kProtocol == CAN_ERR_PROT &&
              error_class::kTransceiver == CAN_ERR_TRX && error_class::kNoAck == CAN_ERR_ACK &&
              error_class::kBusOff == CAN_ERR_BUSOFF && error_class::kBusError == CAN_ERR_BUSERROR &&
              error_class::kRestarted == CAN_ERR_RESTARTED && error_class::kAll == CAN_ERR_MASK);
static_assert(controller_problem::kRxOverflow == CAN_ERR_CRTL_RX_OVERFLOW &&
              controller_problem::kTxOverflow == CAN_ERR_CRTL_TX_OVERFLOW &&
              controller_problem::kRxWarning == CAN_ERR_CRTL_RX_WARNING &&
              controller_problem::kTxWarning == CAN_ERR_CRTL_TX_WARNING &&
              controller_problem::kRxPassive == CAN_ERR_CRTL_RX_PASSIVE &&
              controller_problem::kTxPassive == CAN_ERR_CRTL_TX_PASSIVE);

ErrorFrameInfo DecodeErrorFrame(const Frame& frame) {
  ErrorFrameInfo info;
  if (!frame.error()) return info;
  info.classes = frame.id & error_class::kAll;
  // Error frames always have 8 bytes (CAN_ERR_DLC); a shorter one reads as zeros beyond len.
  auto byte = [&frame](int i) -> std::uint8_t { return i < frame.len ? frame.data[i] : 0; };
  info.arbitration_bit = byte(0);
  info.controller = byte(1);
  info.protocol_type = byte(2);
  info.protocol_location = byte(3);
  info.transceiver = byte(4);
  info.counters_valid = info.has(error_class::kCounters);
  if (info.counters_valid) {
    info.tx_error_count = byte(6);
    info.rx_error_count = byte(7);
  }
  return info;
}

Frame EncodeErrorFrame(const ErrorFrameInfo& info) {
  Frame frame;
  frame.id = kErrorFlag | (info.classes & error_class::kAll) |
             (info.counters_valid ? error_class::kCounters : 0);
  frame.len = 8;
  frame.data = {info.arbitration_bit, info.controller, info.protocol_type, info.protocol_location,
                info.transceiver, 0, info.tx_error_count, info.rx_error_count};
  return frame;
}

void ApplyErrorFrame(const ErrorFrameInfo& info, std::int64_t stamp_ns, BusState* state,
                     BusStats* stats) {
  ++stats->rx_error_frames;
  auto set = [&](ControllerState s) {
    if (state->controller != s) state->changed_ns = stamp_ns;
    state->controller = s;
  };
  if (info.has(error_class::kTxTimeout)) ++stats->tx_timeouts;
  if (info.has(error_class::kLostArbitration)) ++stats->lost_arbitration;
  if (info.has(error_class::kProtocol)) ++stats->protocol_violations;
  if (info.has(error_class::kTransceiver)) ++stats->transceiver_problems;
  if (info.has(error_class::kNoAck)) ++stats->no_ack;
  if (info.has(error_class::kBusError)) ++stats->bus_errors;
  if (info.has(error_class::kRestarted)) {
    ++stats->restarts;
    set(ControllerState::kActive);
  }
  if (info.has(error_class::kController)) {
    ++stats->controller_problems;
    const std::uint8_t c = info.controller;
    if ((c & controller_problem::kRxOverflow) != 0) ++stats->rx_controller_overflows;
    if ((c & controller_problem::kTxOverflow) != 0) ++stats->tx_controller_overflows;
    if ((c & (controller_problem::kRxPassive | controller_problem::kTxPassive)) != 0) {
      ++stats->error_passive;
      if (state->controller != ControllerState::kBusOff) set(ControllerState::kPassive);
    } else if ((c & (controller_problem::kRxWarning | controller_problem::kTxWarning)) != 0) {
      ++stats->error_warning;
      if (state->controller != ControllerState::kBusOff) set(ControllerState::kWarning);
    } else if ((c & controller_problem::kActive) != 0) {
      set(ControllerState::kActive);
    }
  }
  if (info.has(error_class::kBusOff)) {
    ++stats->bus_off;
    set(ControllerState::kBusOff);
  }
  if (info.counters_valid) {
    state->tx_error_count = info.tx_error_count;
    state->rx_error_count = info.rx_error_count;
  }
}

std::string DescribeErrorFrame(const ErrorFrameInfo& info) {
  static constexpr std::pair<std::uint32_t, const char*> kClasses[] = {
      {error_class::kBusOff, "bus-off"},
      {error_class::kController, "controller problem"},
      {error_class::kRestarted, "controller restarted"},
      {error_class::kTxTimeout, "TX timeout"},
      {error_class::kLostArbitration, "lost arbitration"},
      {error_class::kProtocol, "protocol violation"},
      {error_class::kTransceiver, "transceiver problem"},
      {error_class::kNoAck, "no ACK"},
      {error_class::kBusError, "bus error"},
  };
  static constexpr std::pair<std::uint8_t, const char*> kController[] = {
      {controller_problem::kRxOverflow, "RX overflow"}, {controller_problem::kTxOverflow, "TX overflow"},
      {controller_problem::kRxWarning, "RX warning"},   {controller_problem::kTxWarning, "TX warning"},
      {controller_problem::kRxPassive, "RX passive"},   {controller_problem::kTxPassive, "TX passive"},
      {controller_problem::kActive, "back to error-active"},
  };
  std::string text;
  for (const auto& [bit, name] : kClasses) {
    if (!info.has(bit)) continue;
    text += (text.empty() ? "" : "; ") + std::string(name);
    if (bit == error_class::kController) {
      std::string details;
      for (const auto& [cbit, cname] : kController) {
        if ((info.controller & cbit) != 0) details += (details.empty() ? "" : ", ") + std::string(cname);
      }
      text += ": " + (details.empty() ? std::string("unspecified") : details);
    }
    if (bit == error_class::kLostArbitration && info.arbitration_bit != 0) {
      text += fmt::format(" at bit {}", info.arbitration_bit);
    }
    if (bit == error_class::kProtocol) {
      text += fmt::format(" (type 0x{:02x}, location 0x{:02x})", info.protocol_type,
                          info.protocol_location);
    }
  }
  if (info.counters_valid) {
    text += fmt::format("{}error counters TX {} RX {}", text.empty() ? "" : "; ",
                        info.tx_error_count, info.rx_error_count);
  }
  return text.empty() ? "error frame without class bits" : text;
}

}  // namespace cubreach::socketcan
