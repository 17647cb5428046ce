// The LM628/LM629 command set, status byte, signals register, control words and data word
// layouts (TI LM628/LM629 datasheet SNVS781C: host interface, Table 2, p16-24). Pure constexpr
// values and decoders: shared by the host driver (lm629/driver.h), the chip model (sim/) and the
// firmware. Names here are stable: other modules depend on them.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace tvs::lm629 {

// ---------------------------------------------------------------------------------------
// Command codes (datasheet Table 2, "LM628/629 user command set";
// the codes agree across the datasheet and every driver surveyed).
// ---------------------------------------------------------------------------------------

enum class Lm629Command : uint8_t {
  kReset = 0x00,                          // RESET: reset the chip (p14)
  kStartMotion = 0x01,                    // STT: transfer trajectory buffers, start
  kDefineHome = 0x02,                     // DFH: current position := 0
  kSetIndexPosition = 0x03,               // SIP: latch position at the next index pulse
  kUpdateFilter = 0x04,                   // UDF: transfer filter buffers to the working filter
  kPort8 = 0x05,                          // PORT8: 8-bit motor output (reset default)
  kPort12 = 0x06,                         // PORT12: 12-bit DAC output (LM628 only)
  kReadDesiredVelocity = 0x07,            // RDDV: 32-bit signed 16.16 counts/sample
  kReadDesiredPosition = 0x08,            // RDDP: 32-bit signed counts
  kReadIndexPosition = 0x09,              // RDIP: 32-bit signed counts
  kReadRealPosition = 0x0A,               // RDRP: 32-bit signed counts
  kReadRealVelocity = 0x0B,               // RDRV: 16-bit signed integer counts/sample
  kReadSignals = 0x0C,                    // RDSIGS: 16-bit signals register
  kReadIntegrationSum = 0x0D,             // RDSUM: 16-bit integration term
  kLoadPositionErrorForStop = 0x1A,       // LPES: error threshold, motor off on excess
  kLoadPositionErrorForInterrupt = 0x1B,  // LPEI: error threshold, flag/interrupt only
  kMaskInterrupts = 0x1C,                 // MSKI: 1 = condition drives HI
  kResetInterrupts = 0x1D,                // RSTI: 0 = clear the flag
  kLoadFilter = 0x1E,                     // LFIL: filter control word + kp/ki/kd/il
  kLoadTrajectory = 0x1F,                 // LTRJ: trajectory control word + acc/vel/pos
  kSetBreakpointAbsolute = 0x20,          // SBPA: absolute breakpoint
  kSetBreakpointRelative = 0x21,          // SBPR: breakpoint relative to the target
};
// RDSTAT has no command code: it is a plain read of the command port (PS low), allowed
// even while busy (datasheet p21). See Lm629Port::ReadStatus().

/// The byte written to the command port for `command`.
constexpr uint8_t CommandCode(Lm629Command command) { return static_cast<uint8_t>(command); }

/// Direction of the data words that follow a command byte.
enum class DataDirection : uint8_t {
  kNone,   // no data words
  kWrite,  // host writes data words (high byte first)
  kRead,   // host reads data words (high byte first)
};

/// Static facts about one command. For LFIL and LTRJ the number of words depends on the
/// control word (the first data word): `min_words` counts the control word alone and
/// `max_words` every optional word; use FilterDataWordCount()/TrajectoryDataWordCount().
struct CommandInfo {
  Lm629Command command;
  std::string_view mnemonic;  // datasheet mnemonic, e.g. "LTRJ"
  DataDirection direction;
  uint8_t min_words;  // 16-bit data words
  uint8_t max_words;
  bool allowed_during_motion;  // datasheet Table 2 notes 4-6 (STT: only if acc unchanged)
};

/// Every command, in code order (datasheet Table 2, "Host data").
inline constexpr std::array<CommandInfo, 22> kCommandTable = {{
    {Lm629Command::kReset, "RESET", DataDirection::kNone, 0, 0, true},
    {Lm629Command::kStartMotion, "STT", DataDirection::kNone, 0, 0, true},
    {Lm629Command::kDefineHome, "DFH", DataDirection::kNone, 0, 0, true},
    {Lm629Command::kSetIndexPosition, "SIP", DataDirection::kNone, 0, 0, true},
    {Lm629Command::kUpdateFilter, "UDF", DataDirection::kNone, 0, 0, true},
    {Lm629Command::kPort8, "PORT8", DataDirection::kNone, 0, 0, false},
    {Lm629Command::kPort12, "PORT12", DataDirection::kNone, 0, 0, false},
    {Lm629Command::kReadDesiredVelocity, "RDDV", DataDirection::kRead, 2, 2, true},
    {Lm629Command::kReadDesiredPosition, "RDDP", DataDirection::kRead, 2, 2, true},
    {Lm629Command::kReadIndexPosition, "RDIP", DataDirection::kRead, 2, 2, true},
    {Lm629Command::kReadRealPosition, "RDRP", DataDirection::kRead, 2, 2, true},
    {Lm629Command::kReadRealVelocity, "RDRV", DataDirection::kRead, 1, 1, true},
    {Lm629Command::kReadSignals, "RDSIGS", DataDirection::kRead, 1, 1, true},
    {Lm629Command::kReadIntegrationSum, "RDSUM", DataDirection::kRead, 1, 1, true},
    {Lm629Command::kLoadPositionErrorForStop, "LPES", DataDirection::kWrite, 1, 1, true},
    {Lm629Command::kLoadPositionErrorForInterrupt, "LPEI", DataDirection::kWrite, 1, 1, true},
    {Lm629Command::kMaskInterrupts, "MSKI", DataDirection::kWrite, 1, 1, true},
    {Lm629Command::kResetInterrupts, "RSTI", DataDirection::kWrite, 1, 1, true},
    {Lm629Command::kLoadFilter, "LFIL", DataDirection::kWrite, 1, 5, true},
    {Lm629Command::kLoadTrajectory, "LTRJ", DataDirection::kWrite, 1, 7, true},
    {Lm629Command::kSetBreakpointAbsolute, "SBPA", DataDirection::kWrite, 2, 2, true},
    {Lm629Command::kSetBreakpointRelative, "SBPR", DataDirection::kWrite, 2, 2, true},
}};

/// The table entry for a command byte, or nullopt for a code the datasheet does not define
/// (what the chip does with those is UNCERTAIN, docs/simulator.md UNCERTAIN point 10).
std::optional<CommandInfo> FindCommand(uint8_t code);

/// The table entry for `command` (always exists).
const CommandInfo& Info(Lm629Command command);

/// The datasheet mnemonic, e.g. "LFIL".
std::string_view Mnemonic(Lm629Command command);

// ---------------------------------------------------------------------------------------
// Data word layouts (datasheet p14 "Reading and writing", p18-19 LFIL/LTRJ, p22-24 reads:
// "the first byte written/read is the more significant").
// Every transfer is a whole number of 16-bit words, each word high byte first; a 32-bit
// value is two words, high word first. So the bus carries plain big-endian bytes.
// ---------------------------------------------------------------------------------------

/// The two bus bytes of one data word, in bus order: {high byte, low byte}.
constexpr std::array<uint8_t, 2> WordToBytes(uint16_t word) {
  return {static_cast<uint8_t>(word >> 8), static_cast<uint8_t>(word & 0xFF)};
}
/// The data word from its two bus bytes in bus order.
constexpr uint16_t BytesToWord(uint8_t high, uint8_t low) {
  return static_cast<uint16_t>((high << 8) | low);
}
/// The two data words of a 32-bit value, in bus order: {high word, low word}.
constexpr std::array<uint16_t, 2> LongToWords(uint32_t value) {
  return {static_cast<uint16_t>(value >> 16), static_cast<uint16_t>(value & 0xFFFF)};
}
/// The 32-bit value from its two data words in bus order.
constexpr uint32_t WordsToLong(uint16_t high, uint16_t low) {
  return (static_cast<uint32_t>(high) << 16) | low;
}

// Data ranges (datasheet p19-20 LTRJ/SBPA, p22-24 reads, Table 2).
inline constexpr int32_t kMinPositionCounts = -0x40000000;      // C0000000h = -2^30
inline constexpr int32_t kMaxPositionCounts = 0x3FFFFFFF;       // 2^30 - 1
inline constexpr uint32_t kMaxVelocityWord = 0x3FFFFFFF;        // 16.16 counts/sample, positive
inline constexpr uint32_t kMaxAccelerationWord = 0x3FFFFFFF;    // 16.16 counts/sample^2
inline constexpr uint16_t kMaxPositionErrorThreshold = 0x7FFF;  // LPEI/LPES data range
inline constexpr uint16_t kMaxFilterCoefficient = 0x7FFF;       // kp, ki, kd, il: positive only

// ---------------------------------------------------------------------------------------
// Status byte (RDSTAT; datasheet p21-22 Table 7).
// ---------------------------------------------------------------------------------------

inline constexpr uint8_t kStatusBusy = 0x01;                // bit 0: busy (busy bit)
inline constexpr uint8_t kStatusCommandError = 0x02;        // bit 1 [int]
inline constexpr uint8_t kStatusTrajectoryComplete = 0x04;  // bit 2 [int]: on target | off
inline constexpr uint8_t kStatusIndexPulse = 0x08;          // bit 3 [int]: index captured
inline constexpr uint8_t kStatusWrapAround = 0x10;          // bit 4 [int]
inline constexpr uint8_t kStatusPositionError = 0x20;       // bit 5 [int]: excessive error
inline constexpr uint8_t kStatusBreakpoint = 0x40;          // bit 6 [int]: breakpoint reached
inline constexpr uint8_t kStatusMotorOff = 0x80;            // bit 7: live level, not latched

// Reset check values (datasheet pin-27 text as quoted by slgrobotics; datasheet
// p14). Bit 6 (breakpoint) may or may not be set after reset, hence the mask 0BFh.
inline constexpr uint8_t kResetCheckMask = 0xBF;
inline constexpr uint8_t kStatusAfterReset = 0x84;      // or C4h: motor off + traj. complete
inline constexpr uint8_t kStatusAfterResetRsti = 0x80;  // or C0h: motor off only

/// The status byte, one field per bit.
struct StatusByte {
  bool busy = false;
  bool command_error = false;
  bool trajectory_complete = false;
  bool index_pulse = false;
  bool wrap_around = false;
  bool position_error = false;
  bool breakpoint_reached = false;
  bool motor_off = false;

  static constexpr StatusByte Decode(uint8_t raw) {
    StatusByte s;
    s.busy = (raw & kStatusBusy) != 0;
    s.command_error = (raw & kStatusCommandError) != 0;
    s.trajectory_complete = (raw & kStatusTrajectoryComplete) != 0;
    s.index_pulse = (raw & kStatusIndexPulse) != 0;
    s.wrap_around = (raw & kStatusWrapAround) != 0;
    s.position_error = (raw & kStatusPositionError) != 0;
    s.breakpoint_reached = (raw & kStatusBreakpoint) != 0;
    s.motor_off = (raw & kStatusMotorOff) != 0;
    return s;
  }
  constexpr uint8_t Encode() const {
    return static_cast<uint8_t>(
        (busy ? kStatusBusy : 0) | (command_error ? kStatusCommandError : 0) |
        (trajectory_complete ? kStatusTrajectoryComplete : 0) |
        (index_pulse ? kStatusIndexPulse : 0) | (wrap_around ? kStatusWrapAround : 0) |
        (position_error ? kStatusPositionError : 0) | (breakpoint_reached ? kStatusBreakpoint : 0) |
        (motor_off ? kStatusMotorOff : 0));
  }
  friend bool operator==(const StatusByte&, const StatusByte&) = default;
};

// ---------------------------------------------------------------------------------------
// Interrupt conditions for MSKI and RSTI (datasheet p16-17): the
// data word's bits 1-6 are the status byte's bits 1-6; other bits are ignored (we send 0).
// MSKI: 1 = the condition drives HI. RSTI: 0 = clear that flag, 1 = leave it.
// ---------------------------------------------------------------------------------------

struct InterruptSet {
  bool command_error = false;        // bit 1
  bool trajectory_complete = false;  // bit 2
  bool index_pulse = false;          // bit 3
  bool wrap_around = false;          // bit 4
  bool position_error = false;       // bit 5
  bool breakpoint_reached = false;   // bit 6

  static constexpr InterruptSet None() { return {}; }
  static constexpr InterruptSet All() { return {true, true, true, true, true, true}; }

  /// Bits 1-6 set for the selected conditions (the MSKI data word).
  constexpr uint16_t Bits() const {
    return static_cast<uint16_t>(
        (command_error ? kStatusCommandError : 0) |
        (trajectory_complete ? kStatusTrajectoryComplete : 0) |
        (index_pulse ? kStatusIndexPulse : 0) | (wrap_around ? kStatusWrapAround : 0) |
        (position_error ? kStatusPositionError : 0) | (breakpoint_reached ? kStatusBreakpoint : 0));
  }
  static constexpr InterruptSet FromBits(uint16_t bits) {
    InterruptSet s;
    s.command_error = (bits & kStatusCommandError) != 0;
    s.trajectory_complete = (bits & kStatusTrajectoryComplete) != 0;
    s.index_pulse = (bits & kStatusIndexPulse) != 0;
    s.wrap_around = (bits & kStatusWrapAround) != 0;
    s.position_error = (bits & kStatusPositionError) != 0;
    s.breakpoint_reached = (bits & kStatusBreakpoint) != 0;
    return s;
  }
  friend bool operator==(const InterruptSet&, const InterruptSet&) = default;
};

/// Bits 1-6 of the MSKI/RSTI data word.
inline constexpr uint16_t kInterruptBitsMask = 0x007E;

/// The MSKI data word that enables exactly `enabled`.
constexpr uint16_t MskiWord(InterruptSet enabled) { return enabled.Bits(); }
/// The RSTI data word that clears exactly `to_clear` (zero bits clear; bits outside 1-6 are
/// written as 0). Clearing everything gives 0000h, the value every driver sends.
constexpr uint16_t RstiWord(InterruptSet to_clear) {
  return static_cast<uint16_t>(~to_clear.Bits() & kInterruptBitsMask);
}

// ---------------------------------------------------------------------------------------
// Signals register (RDSIGS, 16 bits; datasheet p22-23).
// ---------------------------------------------------------------------------------------

inline constexpr uint16_t kSignalAcquireNextIndex = 0x0001;     // bit 0: set by SIP
inline constexpr uint16_t kSignalStatusCopyMask = 0x00FE;       // bits 1-7: status bits 1-7
inline constexpr uint16_t kSignalEightBitOutput = 0x0100;       // bit 8: PORT8 / reset
inline constexpr uint16_t kSignalStopOnPositionError = 0x0200;  // bit 9: LPES (LPEI clears)
inline constexpr uint16_t kSignalOnTarget = 0x0400;             // bit 10
inline constexpr uint16_t kSignalVelocityMode = 0x0800;         // bit 11
inline constexpr uint16_t kSignalForwardDirection = 0x1000;     // bit 12 (velocity mode)
inline constexpr uint16_t kSignalUpdateFilterPending = 0x2000;  // bit 13: UDF this sample
inline constexpr uint16_t kSignalAccelerationLoaded = 0x4000;   // bit 14: cleared by STT
inline constexpr uint16_t kSignalHostInterrupt = 0x8000;        // bit 15: mirrors HI

struct Signals {
  bool acquire_next_index = false;
  StatusByte status;  // bits 1-7 (busy is always false: bit 0 means something else here)
  bool eight_bit_output = false;
  bool stop_on_position_error = false;
  bool on_target = false;
  bool velocity_mode = false;
  bool forward_direction = false;
  bool update_filter_pending = false;
  bool acceleration_loaded = false;
  bool host_interrupt = false;

  static constexpr Signals Decode(uint16_t raw) {
    Signals s;
    s.acquire_next_index = (raw & kSignalAcquireNextIndex) != 0;
    s.status = StatusByte::Decode(static_cast<uint8_t>(raw & kSignalStatusCopyMask));
    s.eight_bit_output = (raw & kSignalEightBitOutput) != 0;
    s.stop_on_position_error = (raw & kSignalStopOnPositionError) != 0;
    s.on_target = (raw & kSignalOnTarget) != 0;
    s.velocity_mode = (raw & kSignalVelocityMode) != 0;
    s.forward_direction = (raw & kSignalForwardDirection) != 0;
    s.update_filter_pending = (raw & kSignalUpdateFilterPending) != 0;
    s.acceleration_loaded = (raw & kSignalAccelerationLoaded) != 0;
    s.host_interrupt = (raw & kSignalHostInterrupt) != 0;
    return s;
  }
  constexpr uint16_t Encode() const {
    return static_cast<uint16_t>(
        (acquire_next_index ? kSignalAcquireNextIndex : 0) |
        (status.Encode() & kSignalStatusCopyMask) | (eight_bit_output ? kSignalEightBitOutput : 0) |
        (stop_on_position_error ? kSignalStopOnPositionError : 0) |
        (on_target ? kSignalOnTarget : 0) | (velocity_mode ? kSignalVelocityMode : 0) |
        (forward_direction ? kSignalForwardDirection : 0) |
        (update_filter_pending ? kSignalUpdateFilterPending : 0) |
        (acceleration_loaded ? kSignalAccelerationLoaded : 0) |
        (host_interrupt ? kSignalHostInterrupt : 0));
  }
  friend bool operator==(const Signals&, const Signals&) = default;
};

// ---------------------------------------------------------------------------------------
// LFIL filter control word (datasheet p18-19). Coefficient words
// follow in the fixed order kp, ki, kd, il, only those flagged.
// ---------------------------------------------------------------------------------------

inline constexpr uint16_t kFilterLoadKp = 0x0008;  // bit 3
inline constexpr uint16_t kFilterLoadKi = 0x0004;  // bit 2
inline constexpr uint16_t kFilterLoadKd = 0x0002;  // bit 1
inline constexpr uint16_t kFilterLoadIl = 0x0001;  // bit 0
inline constexpr uint16_t kFilterLoadMask = 0x000F;
inline constexpr int kFilterDerivativeShift = 8;  // bits 15-8: ds

/// Builds the LFIL control word. The derivative sampling interval is (ds + 1) samples; the
/// chip does not remember ds separately, so every LFIL must carry it (datasheet p19).
/// Example (AN-693): FilterControlWord().WithDerivativeSampling(0).LoadKp().word() == 0x0008.
class FilterControlWord {
 public:
  constexpr FilterControlWord() = default;

  /// ds: derivative sampled every (ds + 1) sample periods (0-255).
  constexpr FilterControlWord& WithDerivativeSampling(uint8_t ds) {
    word_ = static_cast<uint16_t>((word_ & 0x00FF) | (ds << kFilterDerivativeShift));
    return *this;
  }
  constexpr FilterControlWord& LoadKp() { return Set(kFilterLoadKp); }
  constexpr FilterControlWord& LoadKi() { return Set(kFilterLoadKi); }
  constexpr FilterControlWord& LoadKd() { return Set(kFilterLoadKd); }
  constexpr FilterControlWord& LoadIl() { return Set(kFilterLoadIl); }
  constexpr FilterControlWord& LoadAll() { return Set(kFilterLoadMask); }

  /// Interprets a control word received by the chip (bits 7-4 are ignored).
  static constexpr FilterControlWord FromWord(uint16_t word) {
    FilterControlWord w;
    w.word_ = word;
    return w;
  }

  constexpr uint16_t word() const { return word_; }
  constexpr uint8_t derivative_sampling() const {
    return static_cast<uint8_t>(word_ >> kFilterDerivativeShift);
  }
  constexpr bool loads_kp() const { return (word_ & kFilterLoadKp) != 0; }
  constexpr bool loads_ki() const { return (word_ & kFilterLoadKi) != 0; }
  constexpr bool loads_kd() const { return (word_ & kFilterLoadKd) != 0; }
  constexpr bool loads_il() const { return (word_ & kFilterLoadIl) != 0; }
  /// Data words LFIL carries with this control word, the control word included (1-5).
  constexpr int DataWordCount() const {
    return 1 + (loads_kp() ? 1 : 0) + (loads_ki() ? 1 : 0) + (loads_kd() ? 1 : 0) +
           (loads_il() ? 1 : 0);
  }
  friend bool operator==(const FilterControlWord&, const FilterControlWord&) = default;

 private:
  constexpr FilterControlWord& Set(uint16_t bits) {
    word_ = static_cast<uint16_t>(word_ | bits);
    return *this;
  }
  uint16_t word_ = 0;
};

// ---------------------------------------------------------------------------------------
// LTRJ trajectory control word (datasheet p19-20 Tables 5/6). Data
// words follow in the fixed order acceleration, velocity, position (each two words).
// ---------------------------------------------------------------------------------------

inline constexpr uint16_t kTrajForwardDirection = 0x1000;      // bit 12 (velocity mode)
inline constexpr uint16_t kTrajVelocityMode = 0x0800;          // bit 11
inline constexpr uint16_t kTrajStopSmoothly = 0x0400;          // bit 10
inline constexpr uint16_t kTrajStopAbruptly = 0x0200;          // bit 9
inline constexpr uint16_t kTrajMotorOff = 0x0100;              // bit 8
inline constexpr uint16_t kTrajLoadAcceleration = 0x0020;      // bit 5
inline constexpr uint16_t kTrajAccelerationRelative = 0x0010;  // bit 4
inline constexpr uint16_t kTrajLoadVelocity = 0x0008;          // bit 3
inline constexpr uint16_t kTrajVelocityRelative = 0x0004;      // bit 2
inline constexpr uint16_t kTrajLoadPosition = 0x0002;          // bit 1
inline constexpr uint16_t kTrajPositionRelative = 0x0001;      // bit 0
inline constexpr uint16_t kTrajStopMask = 0x0700;              // bits 8-10, mutually exclusive

enum class Direction : uint8_t { kForward, kReverse };
enum class Reference : uint8_t { kAbsolute, kRelative };
/// Manual stop requested by LTRJ bits 8-10 (takes effect at STT). Position-mode moves stop
/// by themselves at the target; velocity mode needs one of these (AN-693 stop module).
enum class StopMode : uint8_t {
  kNone,      // no stop bit
  kSmoothly,  // bit 10: decelerate at the programmed acceleration
  kAbruptly,  // bit 9: target := current position (maximum deceleration)
  kMotorOff,  // bit 8: output the zero-drive code
};

/// Builds the LTRJ control word. Examples from the datasheet / AN-693 / drivers:
///   TrajectoryControlWord().LoadAcceleration().LoadVelocity().LoadPosition() -> 002Ah
///   TrajectoryControlWord().VelocityMode(Direction::kForward).LoadAcceleration()
///       .LoadVelocity()                                                    -> 1828h
///   TrajectoryControlWord().Stop(StopMode::kSmoothly)                        -> 0400h
/// Only one stop mode can be set (Stop() replaces the previous one), which keeps the
/// datasheet's "bits 8-10 mutually exclusive" rule true by construction.
class TrajectoryControlWord {
 public:
  constexpr TrajectoryControlWord() = default;

  constexpr TrajectoryControlWord& PositionMode() {
    word_ = static_cast<uint16_t>(word_ & ~(kTrajVelocityMode | kTrajForwardDirection));
    return *this;
  }
  constexpr TrajectoryControlWord& VelocityMode(Direction direction) {
    word_ = static_cast<uint16_t>((word_ & ~kTrajForwardDirection) | kTrajVelocityMode |
                                  (direction == Direction::kForward ? kTrajForwardDirection : 0));
    return *this;
  }
  constexpr TrajectoryControlWord& Stop(StopMode mode) {
    uint16_t bit = 0;
    switch (mode) {
      case StopMode::kNone:
        bit = 0;
        break;
      case StopMode::kSmoothly:
        bit = kTrajStopSmoothly;
        break;
      case StopMode::kAbruptly:
        bit = kTrajStopAbruptly;
        break;
      case StopMode::kMotorOff:
        bit = kTrajMotorOff;
        break;
    }
    word_ = static_cast<uint16_t>((word_ & ~kTrajStopMask) | bit);
    return *this;
  }
  constexpr TrajectoryControlWord& LoadAcceleration(Reference ref = Reference::kAbsolute) {
    return Load(kTrajLoadAcceleration, kTrajAccelerationRelative, ref);
  }
  constexpr TrajectoryControlWord& LoadVelocity(Reference ref = Reference::kAbsolute) {
    return Load(kTrajLoadVelocity, kTrajVelocityRelative, ref);
  }
  constexpr TrajectoryControlWord& LoadPosition(Reference ref = Reference::kAbsolute) {
    return Load(kTrajLoadPosition, kTrajPositionRelative, ref);
  }

  /// Interprets a control word received by the chip (unused bits are kept but ignored).
  static constexpr TrajectoryControlWord FromWord(uint16_t word) {
    TrajectoryControlWord w;
    w.word_ = word;
    return w;
  }

  constexpr uint16_t word() const { return word_; }
  constexpr bool velocity_mode() const { return (word_ & kTrajVelocityMode) != 0; }
  constexpr Direction direction() const {
    return (word_ & kTrajForwardDirection) != 0 ? Direction::kForward : Direction::kReverse;
  }
  /// The stop requested; kNone also when several stop bits are set (see stop_bits_valid()).
  constexpr StopMode stop() const {
    switch (word_ & kTrajStopMask) {
      case kTrajStopSmoothly:
        return StopMode::kSmoothly;
      case kTrajStopAbruptly:
        return StopMode::kAbruptly;
      case kTrajMotorOff:
        return StopMode::kMotorOff;
      default:
        return StopMode::kNone;
    }
  }
  /// False when more than one of bits 8-10 is set (the datasheet forbids it; a word from
  /// FromWord() can carry it, the builder cannot produce it).
  constexpr bool stop_bits_valid() const {
    const uint16_t s = word_ & kTrajStopMask;
    return (s & (s - 1)) == 0;
  }
  constexpr bool loads_acceleration() const { return (word_ & kTrajLoadAcceleration) != 0; }
  constexpr bool loads_velocity() const { return (word_ & kTrajLoadVelocity) != 0; }
  constexpr bool loads_position() const { return (word_ & kTrajLoadPosition) != 0; }
  constexpr Reference acceleration_reference() const { return Ref(kTrajAccelerationRelative); }
  constexpr Reference velocity_reference() const { return Ref(kTrajVelocityRelative); }
  constexpr Reference position_reference() const { return Ref(kTrajPositionRelative); }
  /// Data words LTRJ carries with this control word, the control word included (1-7).
  constexpr int DataWordCount() const {
    return 1 + (loads_acceleration() ? 2 : 0) + (loads_velocity() ? 2 : 0) +
           (loads_position() ? 2 : 0);
  }
  friend bool operator==(const TrajectoryControlWord&, const TrajectoryControlWord&) = default;

 private:
  constexpr TrajectoryControlWord& Load(uint16_t load_bit, uint16_t rel_bit, Reference ref) {
    word_ = static_cast<uint16_t>((word_ & ~rel_bit) | load_bit |
                                  (ref == Reference::kRelative ? rel_bit : 0));
    return *this;
  }
  constexpr Reference Ref(uint16_t rel_bit) const {
    return (word_ & rel_bit) != 0 ? Reference::kRelative : Reference::kAbsolute;
  }
  uint16_t word_ = 0;
};

/// Data words (control word included) that LFIL carries after `control_word`.
constexpr int FilterDataWordCount(uint16_t control_word) {
  return FilterControlWord::FromWord(control_word).DataWordCount();
}
/// Data words (control word included) that LTRJ carries after `control_word`.
constexpr int TrajectoryDataWordCount(uint16_t control_word) {
  return TrajectoryControlWord::FromWord(control_word).DataWordCount();
}

}  // namespace tvs::lm629
