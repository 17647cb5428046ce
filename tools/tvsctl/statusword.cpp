#include "tools/tvsctl/statusword.h"

#include <array>
#include <cstdio>

namespace tvs::tvsctl {

Cia402State DecodeState(uint16_t sw) {
  // Mask/value pairs from the CiA 402 state table (python-canopen SW_MASK, maxon EPOS_AXIS_STATE).
  // The 0x6F-masked states are tested first: their patterns are also 0x4F-distinct.
  switch (sw & 0x6F) {
    case 0x21:
      return Cia402State::kReadyToSwitchOn;
    case 0x23:
      return Cia402State::kSwitchedOn;
    case 0x27:
      return Cia402State::kOperationEnabled;
    case 0x07:
      return Cia402State::kQuickStopActive;
    default:
      break;
  }
  switch (sw & 0x4F) {
    case 0x00:
      return Cia402State::kNotReadyToSwitchOn;
    case 0x40:
      return Cia402State::kSwitchOnDisabled;
    case 0x0F:
      return Cia402State::kFaultReactionActive;
    case 0x08:
      return Cia402State::kFault;
    default:
      return Cia402State::kUnknown;
  }
}

std::string_view StateName(Cia402State state) {
  switch (state) {
    case Cia402State::kNotReadyToSwitchOn:
      return "Not ready to switch on";
    case Cia402State::kSwitchOnDisabled:
      return "Switch on disabled";
    case Cia402State::kReadyToSwitchOn:
      return "Ready to switch on";
    case Cia402State::kSwitchedOn:
      return "Switched on";
    case Cia402State::kOperationEnabled:
      return "Operation enabled";
    case Cia402State::kQuickStopActive:
      return "Quick stop active";
    case Cia402State::kFaultReactionActive:
      return "Fault reaction active";
    case Cia402State::kFault:
      return "Fault";
    case Cia402State::kUnknown:
      break;
  }
  return "Unknown state";
}

std::string ModeName(int8_t mode) {
  switch (mode) {
    case 0:
      return "no mode";
    case 1:
      return "profile position";
    case 2:
      return "velocity";
    case 3:
      return "profile velocity";
    case 4:
      return "profile torque";
    case 6:
      return "homing";
    case 7:
      return "interpolated position";
    case 8:
      return "cyclic synchronous position";
    case 9:
      return "cyclic synchronous velocity";
    case 10:
      return "cyclic synchronous torque";
    case -1:
      return "EPOS2 position mode";
    case -2:
      return "EPOS2 velocity mode";
    case -3:
      return "EPOS2 current mode";
    case -5:
      return "EPOS2 master encoder mode";
    case -6:
      return "EPOS2 step/direction mode";
    default:
      return "mode " + std::to_string(mode);
  }
}

std::string DescribeBits(uint16_t sw, int8_t mode) {
  const char* bit12 = "bit12";
  const char* bit13 = "bit13";
  if (mode == kModeProfilePosition) {
    bit12 = "set-point-ack";
    bit13 = "following-error";
  } else if (mode == kModeProfileVelocity) {
    bit12 = "speed-zero";
    bit13 = "max-slippage";
  } else if (mode == kModeHoming) {
    bit12 = "homing-attained";
    bit13 = "homing-error";
  }
  const std::array<const char*, 16> names = {"ready-to-switch-on",
                                             "switched-on",
                                             "operation-enabled",
                                             "fault",
                                             "voltage-enabled",
                                             "quick-stop",
                                             "switch-on-disabled",
                                             "warning",
                                             "bit8",
                                             "remote",
                                             "target-reached",
                                             "internal-limit",
                                             bit12,
                                             bit13,
                                             "bit14",
                                             "bit15"};
  std::string out;
  for (size_t bit = 0; bit < names.size(); ++bit) {
    if (sw & (1u << bit)) {
      if (!out.empty()) {
        out += ' ';
      }
      out += names[bit];
    }
  }
  return out;
}

std::string DescribeStatusword(uint16_t sw, int8_t mode) {
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%04X", sw);
  return std::string(hex) + " " + std::string(StateName(DecodeState(sw))) + " [" +
         DescribeBits(sw, mode) + "]";
}

HomingStatus DecodeHomingStatus(uint16_t sw) {
  switch (sw & 0x3400) {
    case 0x0000:
      return HomingStatus::kInProgress;
    case 0x0400:
      return HomingStatus::kInterrupted;
    case 0x1000:
      return HomingStatus::kAttained;
    case 0x1400:
      return HomingStatus::kDone;
    case 0x2000:
      return HomingStatus::kErrorMoving;
    case 0x2400:
      return HomingStatus::kErrorStandstill;
    default:
      return HomingStatus::kUndefined;
  }
}

std::string_view Describe(HomingStatus status) {
  switch (status) {
    case HomingStatus::kInProgress:
      return "homing in progress";
    case HomingStatus::kInterrupted:
      return "homing interrupted or not started";
    case HomingStatus::kAttained:
      return "homing attained, target not reached";
    case HomingStatus::kDone:
      return "homing done";
    case HomingStatus::kErrorMoving:
      return "homing error, velocity not zero";
    case HomingStatus::kErrorStandstill:
      return "homing error, velocity zero";
    case HomingStatus::kUndefined:
      break;
  }
  return "homing status undefined";
}

}  // namespace tvs::tvsctl
