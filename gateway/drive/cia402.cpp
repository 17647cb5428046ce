#include "gateway/drive/cia402.h"

namespace tvs::gateway {

std::string_view Describe(PowerState s) {
  switch (s) {
    case PowerState::kNotReadyToSwitchOn:
      return "not ready to switch on";
    case PowerState::kSwitchOnDisabled:
      return "switch on disabled";
    case PowerState::kReadyToSwitchOn:
      return "ready to switch on";
    case PowerState::kSwitchedOn:
      return "switched on";
    case PowerState::kOperationEnabled:
      return "operation enabled";
    case PowerState::kQuickStopActive:
      return "quick stop active";
    case PowerState::kFaultReactionActive:
      return "fault reaction active";
    case PowerState::kFault:
      return "fault";
  }
  return "?";
}

Cia402Command DecodeControlword(uint16_t cw) {
  if ((cw & kCwFaultReset) != 0)
    return Cia402Command::kFaultReset;
  if ((cw & 0x82) == 0x00)
    return Cia402Command::kDisableVoltage;
  if ((cw & 0x86) == 0x02)
    return Cia402Command::kQuickStop;
  if ((cw & 0x87) == 0x06)
    return Cia402Command::kShutdown;
  if ((cw & 0x8F) == 0x07)
    return Cia402Command::kSwitchOn;
  return Cia402Command::kEnableOperation;  // (cw & 0x8F) == 0x0F: the only pattern left
}

uint16_t StateBits(PowerState s) {
  switch (s) {
    case PowerState::kNotReadyToSwitchOn:
      return 0x0000;
    case PowerState::kSwitchOnDisabled:
      return kSwSwitchOnDisabled;  // 0x0040
    case PowerState::kReadyToSwitchOn:
      return kSwQuickStop | kSwReadyToSwitchOn;  // 0x0021
    case PowerState::kSwitchedOn:
      return kSwQuickStop | kSwVoltageEnabled | kSwSwitchedOn | kSwReadyToSwitchOn;  // 0x0033
    case PowerState::kOperationEnabled:
      return kSwQuickStop | kSwVoltageEnabled | kSwOperationEnabled | kSwSwitchedOn |
             kSwReadyToSwitchOn;  // 0x0037
    case PowerState::kQuickStopActive:
      return kSwVoltageEnabled | kSwOperationEnabled | kSwSwitchedOn |
             kSwReadyToSwitchOn;  // 0x0017
    case PowerState::kFaultReactionActive:
      return kSwVoltageEnabled | kSwFault | kSwOperationEnabled | kSwSwitchedOn |
             kSwReadyToSwitchOn;  // 0x001F
    case PowerState::kFault:
      return kSwFault;  // 0x0008: the LM629 output is off in Fault
  }
  return 0;
}

uint16_t ComposeStatusword(PowerState s, const StatusFlags& f) {
  uint16_t w = StateBits(s);
  w |= f.warning ? kSwWarning : 0;
  w |= f.remote ? kSwRemote : 0;
  w |= f.target_reached ? kSwTargetReached : 0;
  w |= f.internal_limit ? kSwInternalLimit : 0;
  w |= f.mode_bit12 ? kSwSetPointAck : 0;
  w |= f.mode_bit13 ? kSwFollowingError : 0;
  w |= f.manufacturer14 ? kSwManufacturer14 : 0;
  w |= f.manufacturer15 ? kSwManufacturer15 : 0;
  return w;
}

Transition PowerStateMachine::Make(PowerState to, uint8_t n1, uint8_t n2) {
  Transition t;
  t.from = state_;
  t.to = to;
  t.numbers = {n1, n2};
  t.count = n2 == 0 ? 1 : 2;
  state_ = to;
  return t;
}

Transition PowerStateMachine::Start() {
  if (state_ != PowerState::kNotReadyToSwitchOn)
    return Transition{state_, state_, {}, 0};
  return Make(PowerState::kSwitchOnDisabled, 0, 1);
}

Transition PowerStateMachine::OnControlword(uint16_t cw, int16_t quick_stop_option) {
  const bool fault_reset_edge =
      (cw & kCwFaultReset) != 0 && (last_controlword_ & kCwFaultReset) == 0;
  last_controlword_ = cw;
  const Transition none{state_, state_, {}, 0};
  const Cia402Command c = DecodeControlword(cw);
  switch (state_) {
    case PowerState::kNotReadyToSwitchOn:
    case PowerState::kFaultReactionActive:
      return none;  // only internal events leave these
    case PowerState::kFault:
      return fault_reset_edge ? Make(PowerState::kSwitchOnDisabled, 15) : none;
    case PowerState::kSwitchOnDisabled:
      return c == Cia402Command::kShutdown ? Make(PowerState::kReadyToSwitchOn, 2) : none;
    case PowerState::kReadyToSwitchOn:
      switch (c) {
        case Cia402Command::kSwitchOn:
          return Make(PowerState::kSwitchedOn, 3);
        case Cia402Command::kEnableOperation:
          return Make(PowerState::kOperationEnabled, 3, 4);
        case Cia402Command::kDisableVoltage:
        case Cia402Command::kQuickStop:
          return Make(PowerState::kSwitchOnDisabled, 7);
        default:
          return none;
      }
    case PowerState::kSwitchedOn:
      switch (c) {
        case Cia402Command::kShutdown:
          return Make(PowerState::kReadyToSwitchOn, 6);
        case Cia402Command::kEnableOperation:
          return Make(PowerState::kOperationEnabled, 4);
        case Cia402Command::kDisableVoltage:
        case Cia402Command::kQuickStop:
          return Make(PowerState::kSwitchOnDisabled, 10);
        default:
          return none;
      }
    case PowerState::kOperationEnabled:
      switch (c) {
        case Cia402Command::kShutdown:
          return Make(PowerState::kReadyToSwitchOn, 8);
        case Cia402Command::kSwitchOn:
          return Make(PowerState::kSwitchedOn, 5);
        case Cia402Command::kDisableVoltage:
          return Make(PowerState::kSwitchOnDisabled, 9);
        case Cia402Command::kQuickStop:
          if (quick_stop_option == 0)
            return Make(PowerState::kSwitchOnDisabled, 11, 12);
          return Make(PowerState::kQuickStopActive, 11);
        default:
          return none;
      }
    case PowerState::kQuickStopActive:
      switch (c) {
        case Cia402Command::kDisableVoltage:
          return Make(PowerState::kSwitchOnDisabled, 12);
        case Cia402Command::kEnableOperation:
          return QuickStopStays(quick_stop_option) ? Make(PowerState::kOperationEnabled, 16) : none;
        default:
          return none;
      }
  }
  return none;
}

Transition PowerStateMachine::OnFault() {
  switch (state_) {
    case PowerState::kFault:
    case PowerState::kFaultReactionActive:
    case PowerState::kNotReadyToSwitchOn:
      return Transition{state_, state_, {}, 0};
    default:
      return Make(PowerState::kFaultReactionActive, 13);
  }
}

Transition PowerStateMachine::OnReactionComplete(int16_t quick_stop_option) {
  if (state_ == PowerState::kFaultReactionActive)
    return Make(PowerState::kFault, 14);
  if (state_ == PowerState::kQuickStopActive && !QuickStopStays(quick_stop_option))
    return Make(PowerState::kSwitchOnDisabled, 12);
  return Transition{state_, state_, {}, 0};
}

}  // namespace tvs::gateway
