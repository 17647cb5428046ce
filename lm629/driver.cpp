#include "lm629/driver.h"

#include <algorithm>

namespace tvs::lm629 {

Lm629Driver::Lm629Driver(Lm629Port& port, const DriverConfig& config)
    : port_(port), config_(config) {
  config_.busy_poll_limit = std::max<uint32_t>(config_.busy_poll_limit, 1);
  config_.reset_poll_limit = std::max<uint32_t>(config_.reset_poll_limit, 1);
  config_.reset_attempts = std::max<uint32_t>(config_.reset_attempts, 1);
}

Result<void, Lm629Error> Lm629Driver::WaitStatus(uint8_t mask,
                                                 uint8_t value,
                                                 uint32_t limit,
                                                 Lm629Error on_timeout) {
  for (uint32_t i = 0; i < limit; ++i) {
    GW_TRY_ASSIGN(const uint8_t status, port_.ReadStatus());
    if ((status & mask) == value)
      return {};
  }
  return Unexpected(on_timeout);
}

Result<BusReply, Lm629Error> Lm629Driver::Execute(const BusBatch& batch) {
  BusReply reply;
  for (const BusOp& op : batch.ops()) {
    switch (op.kind) {
      case BusOpKind::kWaitNotBusy:
        GW_TRY(WaitStatus(kStatusBusy, 0, config_.busy_poll_limit, Lm629Error::kBusyTimeout));
        break;
      case BusOpKind::kWaitReset:
        GW_TRY(WaitStatus(kResetCheckMask,
                          kStatusAfterReset,
                          config_.reset_poll_limit,
                          Lm629Error::kResetFailed));
        break;
      case BusOpKind::kWriteCommand:
        GW_TRY(port_.WriteCommand(op.byte));
        break;
      case BusOpKind::kWriteData:
        GW_TRY(port_.WriteData(op.byte));
        break;
      case BusOpKind::kReadData: {
        GW_TRY_ASSIGN(const uint8_t byte, port_.ReadData());
        reply.Push(byte);
        break;
      }
      case BusOpKind::kReadStatus: {
        GW_TRY_ASSIGN(const uint8_t byte, port_.ReadStatus());
        reply.Push(byte);
        break;
      }
    }
  }
  return reply;
}

Result<void, Lm629Error> Lm629Driver::Reset() {
  initialized_ = false;
  const BusBatch batch = MakeResetBatch();
  for (uint32_t attempt = 0; attempt < config_.reset_attempts; ++attempt) {
    Result<BusReply, Lm629Error> reply = Execute(batch);
    if (!reply.has_value()) {
      const Lm629Error e = reply.error();
      if (e == Lm629Error::kResetFailed || e == Lm629Error::kBusyTimeout)
        continue;
      return Unexpected(e);
    }
    if (CheckResetReply(reply->bytes()).has_value()) {
      initialized_ = true;
      return {};
    }
  }
  return Unexpected(Lm629Error::kResetFailed);
}

Result<void, Lm629Error> Lm629Driver::RunWrite(const Result<BusBatch, Lm629Error>& batch) {
  if (!initialized_)
    return Unexpected(Lm629Error::kNotInitialized);
  if (!batch.has_value())
    return Unexpected(batch.error());
  GW_TRY(Execute(batch.value()));
  return {};
}

Result<void, Lm629Error> Lm629Driver::RunStart(const Result<BusBatch, Lm629Error>& batch) {
  if (!initialized_)
    return Unexpected(Lm629Error::kNotInitialized);
  if (!batch.has_value())
    return Unexpected(batch.error());
  GW_TRY_ASSIGN(const BusReply reply, Execute(batch.value()));
  return CheckStartReply(reply.bytes());
}

Result<void, Lm629Error> Lm629Driver::MaskInterrupts(InterruptSet enabled) {
  return RunWrite(MakeMaskInterruptsBatch(enabled));
}

Result<void, Lm629Error> Lm629Driver::ResetInterrupts(InterruptSet to_clear) {
  return RunWrite(MakeResetInterruptsBatch(to_clear));
}

Result<void, Lm629Error> Lm629Driver::LoadPositionErrorThreshold(uint16_t threshold_counts,
                                                                 OnPositionError action) {
  return RunWrite(MakePositionErrorBatch(threshold_counts, action));
}

Result<void, Lm629Error> Lm629Driver::LoadFilter(const FilterParams& params) {
  return RunWrite(MakeLoadFilterBatch(params));
}

Result<void, Lm629Error> Lm629Driver::UpdateFilter() {
  return RunWrite(MakeSimpleCommandBatch(Lm629Command::kUpdateFilter));
}

Result<void, Lm629Error> Lm629Driver::LoadAndUpdateFilter(const FilterParams& params) {
  return RunWrite(MakeLoadAndUpdateFilterBatch(params));
}

Result<void, Lm629Error> Lm629Driver::LoadTrajectory(const TrajectoryParams& params) {
  return RunWrite(MakeLoadTrajectoryBatch(params));
}

Result<void, Lm629Error> Lm629Driver::StartMotion() {
  return RunStart(MakeSimpleCommandBatch(Lm629Command::kStartMotion));
}

Result<void, Lm629Error> Lm629Driver::LoadAndStart(const TrajectoryParams& params) {
  return RunStart(MakeLoadAndStartBatch(params));
}

Result<void, Lm629Error> Lm629Driver::MoveTo(uint32_t acceleration_word,
                                             uint32_t velocity_word,
                                             int32_t position_counts,
                                             Reference reference) {
  TrajectoryParams p;
  p.mode = TrajectoryMode::Position();
  p.acceleration = acceleration_word;
  p.velocity = velocity_word;
  p.position = position_counts;
  p.position_reference = reference;
  return LoadAndStart(p);
}

Result<void, Lm629Error> Lm629Driver::RunVelocity(uint32_t acceleration_word,
                                                  uint32_t velocity_word,
                                                  Direction direction) {
  TrajectoryParams p;
  p.mode = TrajectoryMode::Velocity(direction);
  p.acceleration = acceleration_word;
  p.velocity = velocity_word;
  return LoadAndStart(p);
}

Result<void, Lm629Error> Lm629Driver::Stop(StopMode mode) {
  if (mode == StopMode::kNone)
    return Unexpected(Lm629Error::kInvalidArgument);
  TrajectoryParams p;
  p.stop = mode;
  return LoadAndStart(p);
}

Result<void, Lm629Error> Lm629Driver::SetBreakpoint(int32_t position_counts, Reference reference) {
  return RunWrite(MakeBreakpointBatch(position_counts, reference));
}

Result<void, Lm629Error> Lm629Driver::ArmIndexCapture() {
  return RunWrite(MakeSimpleCommandBatch(Lm629Command::kSetIndexPosition));
}

Result<void, Lm629Error> Lm629Driver::DefineHome() {
  return RunWrite(MakeSimpleCommandBatch(Lm629Command::kDefineHome));
}

Result<void, Lm629Error> Lm629Driver::SelectOutputPort(OutputPort port) {
  return RunWrite(MakeOutputPortBatch(port, config_.chip));
}

Result<StatusByte, Lm629Error> Lm629Driver::ReadStatus() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadStatusBatch()));
  return DecodeStatusReply(reply.bytes());
}

Result<Signals, Lm629Error> Lm629Driver::ReadSignals() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadSignals)));
  return DecodeSignalsReply(reply.bytes());
}

Result<int32_t, Lm629Error> Lm629Driver::ReadIndexPosition() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadIndexPosition)));
  return DecodePositionReply(reply.bytes());
}

Result<int32_t, Lm629Error> Lm629Driver::ReadDesiredPosition() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadDesiredPosition)));
  return DecodePositionReply(reply.bytes());
}

Result<int32_t, Lm629Error> Lm629Driver::ReadRealPosition() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadRealPosition)));
  return DecodePositionReply(reply.bytes());
}

Result<int32_t, Lm629Error> Lm629Driver::ReadDesiredVelocity() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadDesiredVelocity)));
  return DecodeDesiredVelocityReply(reply.bytes());
}

Result<int16_t, Lm629Error> Lm629Driver::ReadRealVelocity() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadRealVelocity)));
  return DecodeSignedWordReply(reply.bytes());
}

Result<int16_t, Lm629Error> Lm629Driver::ReadIntegrationSum() {
  GW_TRY_ASSIGN(const BusReply reply, Execute(MakeReadBatch(Lm629Command::kReadIntegrationSum)));
  return DecodeSignedWordReply(reply.bytes());
}

}  // namespace tvs::lm629
