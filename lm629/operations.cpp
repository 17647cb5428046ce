#include "lm629/operations.h"

namespace tvs::lm629 {
namespace {

bool IsPosition(int32_t counts) {
  return counts >= kMinPositionCounts && counts <= kMaxPositionCounts;
}

Result<void, Lm629Error> CheckReplySize(std::span<const uint8_t> reply, size_t size) {
  if (reply.size() != size)
    return Unexpected(Lm629Error::kProtocolError);
  return {};
}

uint32_t ReplyLong(std::span<const uint8_t> reply) {
  return WordsToLong(BytesToWord(reply[0], reply[1]), BytesToWord(reply[2], reply[3]));
}

}  // namespace

TrajectoryControlWord MakeTrajectoryControlWord(const TrajectoryParams& params) {
  TrajectoryControlWord w;
  if (params.mode.velocity_mode) {
    w.VelocityMode(params.mode.direction);
  } else {
    w.PositionMode();
  }
  w.Stop(params.stop);
  if (params.acceleration)
    w.LoadAcceleration(params.acceleration_reference);
  if (params.velocity)
    w.LoadVelocity(params.velocity_reference);
  if (params.position)
    w.LoadPosition(params.position_reference);
  return w;
}

FilterControlWord MakeFilterControlWord(const FilterParams& params) {
  FilterControlWord w;
  w.WithDerivativeSampling(params.derivative_sampling);
  if (params.kp)
    w.LoadKp();
  if (params.ki)
    w.LoadKi();
  if (params.kd)
    w.LoadKd();
  if (params.il)
    w.LoadIl();
  return w;
}

BusBatch MakeResetBatch() {
  BusBatch b;
  b.AppendCommand(Lm629Command::kReset);
  b.Push(BusOpKind::kWaitReset);
  b.Append(MakeResetInterruptsBatch(InterruptSet::All()));
  b.Push(BusOpKind::kWaitNotBusy);
  b.Push(BusOpKind::kReadStatus);
  return b;
}

BusBatch MakeMaskInterruptsBatch(InterruptSet enabled) {
  BusBatch b;
  b.AppendCommand(Lm629Command::kMaskInterrupts);
  b.AppendWriteWord(MskiWord(enabled));
  return b;
}

BusBatch MakeResetInterruptsBatch(InterruptSet to_clear) {
  BusBatch b;
  b.AppendCommand(Lm629Command::kResetInterrupts);
  b.AppendWriteWord(RstiWord(to_clear));
  return b;
}

Result<BusBatch, Lm629Error> MakePositionErrorBatch(uint16_t threshold_counts,
                                                    OnPositionError action) {
  if (threshold_counts > kMaxPositionErrorThreshold)
    return Unexpected(Lm629Error::kOutOfRange);
  BusBatch b;
  b.AppendCommand(action == OnPositionError::kStopMotor
                      ? Lm629Command::kLoadPositionErrorForStop
                      : Lm629Command::kLoadPositionErrorForInterrupt);
  b.AppendWriteWord(threshold_counts);
  return b;
}

Result<BusBatch, Lm629Error> MakeLoadFilterBatch(const FilterParams& params) {
  for (const std::optional<uint16_t>& c : {params.kp, params.ki, params.kd, params.il}) {
    if (c && *c > kMaxFilterCoefficient)
      return Unexpected(Lm629Error::kOutOfRange);
  }
  BusBatch b;
  b.AppendCommand(Lm629Command::kLoadFilter);
  b.AppendWriteWord(MakeFilterControlWord(params).word());
  for (const std::optional<uint16_t>& c : {params.kp, params.ki, params.kd, params.il}) {
    if (c)
      b.AppendWriteWord(*c);
  }
  return b;
}

Result<BusBatch, Lm629Error> MakeLoadAndUpdateFilterBatch(const FilterParams& params) {
  GW_TRY_ASSIGN(BusBatch b, MakeLoadFilterBatch(params));
  b.AppendCommand(Lm629Command::kUpdateFilter);
  return b;
}

Result<BusBatch, Lm629Error> MakeLoadTrajectoryBatch(const TrajectoryParams& params) {
  if (params.acceleration && *params.acceleration > kMaxAccelerationWord) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  if (params.velocity && *params.velocity > kMaxVelocityWord) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  if (params.position && !IsPosition(*params.position)) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  if (params.acceleration && params.velocity &&
      params.acceleration_reference == Reference::kAbsolute &&
      params.velocity_reference == Reference::kAbsolute &&
      *params.acceleration > *params.velocity) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  BusBatch b;
  b.AppendCommand(Lm629Command::kLoadTrajectory);
  b.AppendWriteWord(MakeTrajectoryControlWord(params).word());
  if (params.acceleration)
    b.AppendWriteLong(*params.acceleration);
  if (params.velocity)
    b.AppendWriteLong(*params.velocity);
  if (params.position)
    b.AppendWriteLong(static_cast<uint32_t>(*params.position));
  return b;
}

Result<BusBatch, Lm629Error> MakeLoadAndStartBatch(const TrajectoryParams& params) {
  GW_TRY_ASSIGN(BusBatch b, MakeLoadTrajectoryBatch(params));
  b.Append(MakeSimpleCommandBatch(Lm629Command::kStartMotion));
  return b;
}

Result<BusBatch, Lm629Error> MakeBreakpointBatch(int32_t position_counts, Reference reference) {
  if (!IsPosition(position_counts))
    return Unexpected(Lm629Error::kOutOfRange);
  BusBatch b;
  b.AppendCommand(reference == Reference::kAbsolute ? Lm629Command::kSetBreakpointAbsolute
                                                    : Lm629Command::kSetBreakpointRelative);
  b.AppendWriteLong(static_cast<uint32_t>(position_counts));
  return b;
}

BusBatch MakeSimpleCommandBatch(Lm629Command command) {
  GW_CHECK(Info(command).direction == DataDirection::kNone);
  BusBatch b;
  b.AppendCommand(command);
  if (command == Lm629Command::kStartMotion) {
    b.Push(BusOpKind::kWaitNotBusy);
    b.Push(BusOpKind::kReadStatus);
  }
  return b;
}

Result<BusBatch, Lm629Error> MakeOutputPortBatch(OutputPort port, ChipVariant chip) {
  if (port == OutputPort::k12Bit && chip == ChipVariant::kLm629) {
    return Unexpected(Lm629Error::kInvalidArgument);
  }
  return MakeSimpleCommandBatch(port == OutputPort::k8Bit ? Lm629Command::kPort8
                                                          : Lm629Command::kPort12);
}

BusBatch MakeReadBatch(Lm629Command command) {
  const CommandInfo& info = Info(command);
  GW_CHECK(info.direction == DataDirection::kRead);
  BusBatch b;
  b.AppendCommand(command);
  for (int i = 0; i < info.max_words; ++i)
    b.AppendReadWord();
  return b;
}

BusBatch MakeReadStatusBatch() {
  BusBatch b;
  b.Push(BusOpKind::kReadStatus);
  return b;
}

Result<StatusByte, Lm629Error> DecodeStatusReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 1));
  return StatusByte::Decode(reply[0]);
}

Result<Signals, Lm629Error> DecodeSignalsReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 2));
  return Signals::Decode(BytesToWord(reply[0], reply[1]));
}

Result<int32_t, Lm629Error> DecodePositionReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 4));
  return static_cast<int32_t>(ReplyLong(reply));
}

Result<int32_t, Lm629Error> DecodeDesiredVelocityReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 4));
  return static_cast<int32_t>(ReplyLong(reply));
}

Result<int16_t, Lm629Error> DecodeSignedWordReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 2));
  return static_cast<int16_t>(BytesToWord(reply[0], reply[1]));
}

Result<void, Lm629Error> CheckResetReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 1));
  if ((reply[0] & kResetCheckMask) != kStatusAfterResetRsti) {
    return Unexpected(Lm629Error::kResetFailed);
  }
  return {};
}

Result<void, Lm629Error> CheckStartReply(std::span<const uint8_t> reply) {
  GW_TRY(CheckReplySize(reply, 1));
  if ((reply[0] & kStatusCommandError) != 0)
    return Unexpected(Lm629Error::kCommandError);
  return {};
}

}  // namespace tvs::lm629
