// Every LM629 host operation as a pure function: parameters in, a BusBatch out (and, for
// reads, a decoder from the reply bytes to a typed value). No I/O: Lm629Driver runs these
// batches over an Lm629Port; the link can ship them to the Arduino unchanged. Each batch
// follows the datasheet busy protocol (datasheet busy bit): a kWaitNotBusy before
// every command byte and before every 16-bit data word, never between a word's two bytes.
#pragma once

#include <cstdint>
#include <optional>
#include <span>

#include "lm629/bus_ops.h"
#include "lm629/commands.h"
#include "lm629/error.h"
#include "protocol/result.h"

namespace tvs::lm629 {

/// LFIL parameters. Only the coefficients present are loaded (the others keep their value
/// in the chip's input buffer). Every coefficient is 0..7FFFh (positive only).
struct FilterParams {
  uint8_t derivative_sampling = 0;  // ds: derivative every (ds + 1) samples
  std::optional<uint16_t> kp;
  std::optional<uint16_t> ki;
  std::optional<uint16_t> kd;
  std::optional<uint16_t> il;  // integration limit
};

/// Position mode or velocity mode (with its direction) for LTRJ.
struct TrajectoryMode {
  bool velocity_mode = false;
  Direction direction = Direction::kForward;  // velocity mode only
  static constexpr TrajectoryMode Position() { return {false, Direction::kForward}; }
  static constexpr TrajectoryMode Velocity(Direction d) { return {true, d}; }
};

/// LTRJ parameters. Absent values are not loaded (the chip keeps its buffered value).
struct TrajectoryParams {
  TrajectoryMode mode = TrajectoryMode::Position();
  StopMode stop = StopMode::kNone;
  std::optional<uint32_t> acceleration;  // 16.16 counts/sample^2, 0..3FFFFFFFh
  Reference acceleration_reference = Reference::kAbsolute;
  std::optional<uint32_t> velocity;  // 16.16 counts/sample, 0..3FFFFFFFh
  Reference velocity_reference = Reference::kAbsolute;
  std::optional<int32_t> position;  // counts, -2^30..2^30-1
  Reference position_reference = Reference::kAbsolute;
};

/// What an excessive position error does (LPEI vs LPES).
enum class OnPositionError : uint8_t {
  kInterruptOnly,  // LPEI: set status bit 5 (and HI if unmasked)
  kStopMotor,      // LPES: the same, and turn the motor off
};

/// Motor output port width. The LM629 has only the 8-bit sign/magnitude PWM output, so it
/// must stay in 8-bit mode: PORT12 would switch the filter output to 12-bit extraction
/// meant for the LM628's multiplexed DAC port, which the LM629's PWM cannot represent
/// (datasheet Table 2; the Mesa driver: "better not").
enum class OutputPort : uint8_t { k8Bit, k12Bit };
enum class ChipVariant : uint8_t { kLm628, kLm629 };

/// The control word LTRJ will send for `params` (no range checks).
TrajectoryControlWord MakeTrajectoryControlWord(const TrajectoryParams& params);
/// The control word LFIL will send for `params`.
FilterControlWord MakeFilterControlWord(const FilterParams& params);

// ---- Write operations. Each returns kOutOfRange when a value is outside the chip's data
// range (the batch is then not built), otherwise the batch.

/// RESET, wait for 84h/C4h (kWaitReset), RSTI 0000h, then one status read (the reply's
/// only byte) that must be 80h/C0h: CheckResetReply() judges it.
BusBatch MakeResetBatch();
/// MSKI: `enabled` conditions drive HI.
BusBatch MakeMaskInterruptsBatch(InterruptSet enabled);
/// RSTI: clears the `to_clear` flags (and HI).
BusBatch MakeResetInterruptsBatch(InterruptSet to_clear);
/// LPEI or LPES with `threshold_counts` (0..7FFFh, else kOutOfRange).
Result<BusBatch, Lm629Error> MakePositionErrorBatch(uint16_t threshold_counts,
                                                    OnPositionError action);
/// LFIL + control word + present coefficients (kp, ki, kd, il order). Does not UDF.
Result<BusBatch, Lm629Error> MakeLoadFilterBatch(const FilterParams& params);
/// LFIL as above, then UDF: the new filter takes effect at the next sample.
Result<BusBatch, Lm629Error> MakeLoadAndUpdateFilterBatch(const FilterParams& params);
/// LTRJ + control word + present values (acceleration, velocity, position order).
/// kOutOfRange also when absolute acceleration and velocity are both loaded and
/// acceleration > velocity (datasheet p20: "must not exceed").
Result<BusBatch, Lm629Error> MakeLoadTrajectoryBatch(const TrajectoryParams& params);
/// LTRJ as above, then STT, then one status read (the reply) checked by CheckStartReply().
Result<BusBatch, Lm629Error> MakeLoadAndStartBatch(const TrajectoryParams& params);
/// SBPA (absolute) or SBPR (relative to the commanded target); -2^30..2^30-1.
Result<BusBatch, Lm629Error> MakeBreakpointBatch(int32_t position_counts, Reference reference);
/// A command without data: STT, DFH, SIP, UDF, PORT8, RESET alone. STT gets the status read
/// (CheckStartReply) appended; the others have an empty reply.
BusBatch MakeSimpleCommandBatch(Lm629Command command);
/// PORT8 / PORT12. kInvalidArgument for PORT12 on an LM629 (see OutputPort).
Result<BusBatch, Lm629Error> MakeOutputPortBatch(OutputPort port, ChipVariant chip);

// ---- Reads: the command, then 1 or 2 words. Decoders check the reply length
// (kProtocolError) and decode high byte / high word first.

/// RDSIGS, RDIP, RDDP, RDRP, RDDV, RDRV or RDSUM. GW_CHECKs that `command` is a read.
BusBatch MakeReadBatch(Lm629Command command);
/// A single RDSTAT (no wait; allowed while busy).
BusBatch MakeReadStatusBatch();

Result<StatusByte, Lm629Error> DecodeStatusReply(std::span<const uint8_t> reply);
Result<Signals, Lm629Error> DecodeSignalsReply(std::span<const uint8_t> reply);
/// RDIP, RDDP, RDRP: signed 32-bit counts.
Result<int32_t, Lm629Error> DecodePositionReply(std::span<const uint8_t> reply);
/// RDDV: signed 16.16 counts/sample.
Result<int32_t, Lm629Error> DecodeDesiredVelocityReply(std::span<const uint8_t> reply);
/// RDRV: signed integer counts/sample; RDSUM: signed integration sum.
Result<int16_t, Lm629Error> DecodeSignedWordReply(std::span<const uint8_t> reply);

/// Judges the reset batch's reply: (status & BFh) == 80h, else kResetFailed.
Result<void, Lm629Error> CheckResetReply(std::span<const uint8_t> reply);
/// Judges the status read after STT: command error (bit 1) -> kCommandError. The flag is
/// latched, so the caller must have cleared it (RSTI) after any earlier command error.
Result<void, Lm629Error> CheckStartReply(std::span<const uint8_t> reply);

}  // namespace tvs::lm629
