// CiA 402 statusword (0x6041) decoding for the master side (CiA 402-2 §6.2.2):
// the power state from the mask/value pairs python-canopen and maxon's EPOS4 library use, the
// named bits, the mode-specific meaning of bits 10, 12 and 13, and mode names (0x6061).
// Pure functions, no I/O; the exact strings are checked in statusword_test.cpp.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "protocol/canopen/cia402_bits.h"

namespace tvs::tvsctl {

enum class Cia402State : uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  // a bit pattern no state has (e.g. 0x0001)
};

// Statusword bits: protocol/canopen/cia402_bits.h (shared with the drive).
using protocol::canopen::kSwFault;
using protocol::canopen::kSwInternalLimit;
using protocol::canopen::kSwOperationEnabled;
using protocol::canopen::kSwQuickStop;
using protocol::canopen::kSwReadyToSwitchOn;
using protocol::canopen::kSwRemote;
using protocol::canopen::kSwSwitchedOn;
using protocol::canopen::kSwSwitchOnDisabled;
using protocol::canopen::kSwTargetReached;
using protocol::canopen::kSwVoltageEnabled;
using protocol::canopen::kSwWarning;
inline constexpr uint16_t kSwBit12 =
    protocol::canopen::kSwSetPointAck;  // PVM speed 0; HMM attained
inline constexpr uint16_t kSwBit13 = protocol::canopen::kSwFollowingError;  // HMM homing error

// Controlword values and bits (CiA 402-2 §6.2.1).
inline constexpr uint16_t kCwDisableVoltage = 0x0000;
inline constexpr uint16_t kCwShutdown = 0x0006;
inline constexpr uint16_t kCwSwitchOn = 0x0007;
inline constexpr uint16_t kCwEnableOperation = 0x000F;
inline constexpr uint16_t kCwNewSetPoint = 0x0010;
inline constexpr uint16_t kCwChangeImmediately = 0x0020;
inline constexpr uint16_t kCwRelative = 0x0040;
inline constexpr uint16_t kCwFaultReset = 0x0080;
inline constexpr uint16_t kCwHalt = 0x0100;

/// Modes of operation (0x6060/0x6061) tvsctl drives.
inline constexpr int8_t kModeProfilePosition = 1;
inline constexpr int8_t kModeProfileVelocity = 3;
inline constexpr int8_t kModeHoming = 6;

/// The power state encoded in bits 0-6 (mask 0x4F or 0x6F, CiA 402 state table).
Cia402State DecodeState(uint16_t statusword);
/// "Switch on disabled", "Operation enabled", ... (CiA 402 names).
std::string_view StateName(Cia402State state);
/// "profile position", "homing", "EPOS2 position mode", "no mode", or "mode 42".
std::string ModeName(int8_t mode);

/// The set bits of `statusword` as short names, space-separated, low bit first. Bits 10, 12
/// and 13 are named for `mode` (0x6061): PPM "set-point-ack"/"following-error", PVM
/// "speed-zero"/"max-slippage", HMM "homing-attained"/"homing-error", otherwise "bit12"/"bit13".
/// Bits 8, 14, 15 (manufacturer-specific) are "bit8", "bit14", "bit15".
std::string DescribeBits(uint16_t statusword, int8_t mode);

/// One line: `0x0237 Operation enabled [ready-to-switch-on switched-on ...]`.
std::string DescribeStatusword(uint16_t statusword, int8_t mode);

/// Homing status from bits 13, 12, 10 (mask 0x3400, CiA 402 homing / python-canopen p402).
enum class HomingStatus : uint8_t {
  kInProgress,       // 0x0000
  kInterrupted,      // 0x0400: halted or not started
  kAttained,         // 0x1000: attained, target not reached yet
  kDone,             // 0x1400
  kErrorMoving,      // 0x2000: error, velocity != 0
  kErrorStandstill,  // 0x2400: error, velocity = 0
  kUndefined,        // 0x3000 / 0x3400
};
HomingStatus DecodeHomingStatus(uint16_t statusword);
std::string_view Describe(HomingStatus status);

}  // namespace tvs::tvsctl
