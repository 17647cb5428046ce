// The CiA 402 power state machine (CiA 402-2 §6.2: states, controlword, statusword) as a pure value
// type: controlword in, transitions (with the standard's numbers) out, statusword composed from the
// state plus the mode/drive flags the caller supplies. No time, no I/O, no chip: the Drive
// (gateway/drive/drive.h) turns transitions into LM629 operations and reports back when a stop ramp
// has finished (OnReactionComplete).
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "protocol/canopen/cia402_bits.h"

namespace tvs::gateway {

enum class PowerState : uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};

std::string_view Describe(PowerState s);

/// Device control commands (CiA 402 §6.3.1), decoded from controlword bits 7, 3, 2, 1, 0
/// with the Beckhoff SSC masks (CiA 402 power state table).
enum class Cia402Command : uint8_t {
  kShutdown,         // 0 x 1 1 0  (cw & 0x87) == 0x06       transitions 2, 6, 8
  kSwitchOn,         // 0 0 1 1 1  (cw & 0x8F) == 0x07       3; in OE: disable operation 5
  kEnableOperation,  // 0 1 1 1 1  (cw & 0x8F) == 0x0F       3+4 from RTSO, 4, 16
  kDisableVoltage,   // 0 x x 0 x  (cw & 0x82) == 0x00       7, 9, 10, 12
  kQuickStop,        // 0 x 0 1 x  (cw & 0x86) == 0x02       7, 10, 11
  kFaultReset,       // bit 7 = 1 (acts only on its rising edge, in Fault)    15
};

Cia402Command DecodeControlword(uint16_t controlword);

// Controlword and statusword bits: protocol/canopen/cia402_bits.h (shared with tvsctl).
using protocol::canopen::kCwChangeImmediately;
using protocol::canopen::kCwEnableOperation;
using protocol::canopen::kCwEnableVoltage;
using protocol::canopen::kCwFaultReset;
using protocol::canopen::kCwHalt;
using protocol::canopen::kCwNewSetPoint;
using protocol::canopen::kCwQuickStop;
using protocol::canopen::kCwRelative;
using protocol::canopen::kCwSwitchOn;
using protocol::canopen::kSwFault;
using protocol::canopen::kSwFollowingError;
using protocol::canopen::kSwInternalLimit;
using protocol::canopen::kSwManufacturer14;
using protocol::canopen::kSwManufacturer15;
using protocol::canopen::kSwOperationEnabled;
using protocol::canopen::kSwQuickStop;
using protocol::canopen::kSwReadyToSwitchOn;
using protocol::canopen::kSwRemote;
using protocol::canopen::kSwSetPointAck;
using protocol::canopen::kSwSwitchedOn;
using protocol::canopen::kSwSwitchOnDisabled;
using protocol::canopen::kSwTargetReached;
using protocol::canopen::kSwVoltageEnabled;
using protocol::canopen::kSwWarning;

/// The state bits (0-6) of `s`. Choice (docs/cia402.md): bit 4 "voltage enabled" is set
/// wherever the LM629 output stage may drive the motor: Switched On, Operation Enabled, Quick
/// Stop Active, Fault Reaction Active (EPOS2 clears it in Switched On; the project's
/// specification asks 0x0233 for Switched On). Bit 5 is 0 outside RTSO/SO/OE.
uint16_t StateBits(PowerState s);

/// Everything in the statusword that is not the power state.
struct StatusFlags {
  bool warning = false;         // bit 7
  bool remote = false;          // bit 9: NMT operational (EPOS)
  bool target_reached = false;  // bit 10
  bool internal_limit = false;  // bit 11
  bool mode_bit12 = false;      // bit 12
  bool mode_bit13 = false;      // bit 13
  bool manufacturer14 = false;  // bit 14
  bool manufacturer15 = false;  // bit 15
};

uint16_t ComposeStatusword(PowerState s, const StatusFlags& flags);

/// One accepted command or event: the transitions taken (CiA numbers; 3+4 for enable from
/// RTSO, 11+12 for quick stop with option 0) and the states at both ends.
struct Transition {
  PowerState from = PowerState::kNotReadyToSwitchOn;
  PowerState to = PowerState::kNotReadyToSwitchOn;
  std::array<uint8_t, 2> numbers{};
  uint8_t count = 0;  // 0 = nothing happened
  bool happened() const { return count != 0; }
  uint8_t last() const { return count == 0 ? 0 : numbers[count - 1]; }
};

class PowerStateMachine {
 public:
  /// 0x605A quick stop option code: 0 coast; 1-4 ramp then Switch On Disabled; 5-8 ramp and
  /// stay in Quick Stop Active. Other values are refused by the OD (limits).
  static bool QuickStopStays(int16_t option) { return option >= 5 && option <= 8; }

  PowerState state() const { return state_; }

  /// Transitions 0 and 1 (power-on, initialisation done): -> Switch On Disabled.
  Transition Start();

  /// A controlword written by the master. `quick_stop_option` = 0x605A. Fault reset acts on
  /// the 0 -> 1 edge of bit 7 only (the previous controlword is remembered here).
  /// Quick stop from OE goes to Quick Stop Active (11); with option 0 (coast) straight on to
  /// Switch On Disabled (11+12). Otherwise the drive calls OnReactionComplete() when the ramp
  /// has stopped the axis.
  Transition OnControlword(uint16_t controlword, int16_t quick_stop_option);

  /// A fault was detected: 13 (any state except Fault/FRA/Not Ready -> FRA). A fault in
  /// Fault Reaction Active or Fault is absorbed (count 0).
  Transition OnFault();

  /// The stop ramp ended: FRA -> Fault (14); QSA -> SOD (12) when the option does not stay.
  Transition OnReactionComplete(int16_t quick_stop_option);

  /// The controlword last passed to OnControlword (for the bit 7 edge).
  uint16_t last_controlword() const { return last_controlword_; }

 private:
  Transition Make(PowerState to, uint8_t n1, uint8_t n2 = 0);

  PowerState state_ = PowerState::kNotReadyToSwitchOn;
  uint16_t last_controlword_ = 0;
};

}  // namespace tvs::gateway
