// CiA 402 controlword and statusword bits (CiA 402-2 §6.2.1-§6.2.2): one definition for the drive
// (gateway/drive) and the master (tools/tvsctl). Command VALUES (0x06 shutdown, 0x0F enable
// operation, ...) are the master's and live in tools/tvsctl; these are single BITS.
#pragma once

#include <cstdint>

namespace tvs::protocol::canopen {

// Controlword 0x6040 bits.
inline constexpr uint16_t kCwSwitchOn = 0x0001;
inline constexpr uint16_t kCwEnableVoltage = 0x0002;
inline constexpr uint16_t kCwQuickStop = 0x0004;  // active low
inline constexpr uint16_t kCwEnableOperation = 0x0008;
inline constexpr uint16_t kCwNewSetPoint = 0x0010;        // PPM bit 4; HMM: homing start
inline constexpr uint16_t kCwChangeImmediately = 0x0020;  // PPM bit 5
inline constexpr uint16_t kCwRelative = 0x0040;           // PPM bit 6
inline constexpr uint16_t kCwFaultReset = 0x0080;
inline constexpr uint16_t kCwHalt = 0x0100;

// Statusword 0x6041 bits.
inline constexpr uint16_t kSwReadyToSwitchOn = 0x0001;
inline constexpr uint16_t kSwSwitchedOn = 0x0002;
inline constexpr uint16_t kSwOperationEnabled = 0x0004;
inline constexpr uint16_t kSwFault = 0x0008;
inline constexpr uint16_t kSwVoltageEnabled = 0x0010;
inline constexpr uint16_t kSwQuickStop = 0x0020;  // 1 = NOT in quick stop
inline constexpr uint16_t kSwSwitchOnDisabled = 0x0040;
inline constexpr uint16_t kSwWarning = 0x0080;
inline constexpr uint16_t kSwRemote = 0x0200;
inline constexpr uint16_t kSwTargetReached = 0x0400;
inline constexpr uint16_t kSwInternalLimit = 0x0800;
inline constexpr uint16_t kSwSetPointAck = 0x1000;     // PPM; PVM speed = 0; HMM homing attained
inline constexpr uint16_t kSwFollowingError = 0x2000;  // PPM; HMM homing error
inline constexpr uint16_t kSwManufacturer14 = 0x4000;
inline constexpr uint16_t kSwManufacturer15 = 0x8000;  // here: position referenced to home

}  // namespace tvs::protocol::canopen
