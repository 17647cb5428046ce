#include "protocol/canopen/nmt.h"

namespace tvs::protocol::canopen {

CanFrame EncodeNmtCommand(NmtCommand command, uint8_t node_id) {
  CanFrame f;
  f.id = kNmtCobId;
  f.len = 2;
  f.data[0] = static_cast<uint8_t>(command);
  f.data[1] = node_id;
  return f;
}

Result<NmtRequest, NmtDecodeError> DecodeNmtCommand(const CanFrame& frame) {
  if (frame.extended || frame.id != kNmtCobId)
    return Unexpected(NmtDecodeError::kWrongCobId);
  if (frame.rtr)
    return Unexpected(NmtDecodeError::kRemoteFrame);
  if (frame.len != 2)
    return Unexpected(NmtDecodeError::kWrongLength);
  const uint8_t cs = frame.data[0];
  switch (static_cast<NmtCommand>(cs)) {
    case NmtCommand::kStart:
    case NmtCommand::kStop:
    case NmtCommand::kEnterPreOperational:
    case NmtCommand::kResetNode:
    case NmtCommand::kResetCommunication:
      break;
    default:
      return Unexpected(NmtDecodeError::kUnknownCommand);
  }
  if (frame.data[1] > kMaxNodeId)
    return Unexpected(NmtDecodeError::kBadNodeId);
  return NmtRequest{static_cast<NmtCommand>(cs), frame.data[1]};
}

CanFrame EncodeBootUp(uint8_t node_id) { return EncodeHeartbeat(node_id, NmtState::kInitialising); }

CanFrame EncodeHeartbeat(uint8_t node_id, NmtState state) {
  CanFrame f;
  f.id = kErrorControlCobIdBase + node_id;
  f.len = 1;
  f.data[0] = static_cast<uint8_t>(state);
  return f;
}

Result<ErrorControlMessage, NmtDecodeError> DecodeErrorControl(const CanFrame& frame) {
  if (frame.extended || frame.id <= kErrorControlCobIdBase ||
      frame.id > kErrorControlCobIdBase + kMaxNodeId) {
    return Unexpected(NmtDecodeError::kWrongCobId);
  }
  if (frame.rtr)
    return Unexpected(NmtDecodeError::kRemoteFrame);
  if (frame.len != 1)
    return Unexpected(NmtDecodeError::kWrongLength);
  const uint8_t byte = frame.data[0] & 0x7F;  // bit 7: node-guarding toggle
  switch (static_cast<NmtState>(byte)) {
    case NmtState::kInitialising:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational:
      break;
    default:
      return Unexpected(NmtDecodeError::kUnknownState);
  }
  return ErrorControlMessage{static_cast<uint8_t>(frame.id - kErrorControlCobIdBase),
                             static_cast<NmtState>(byte)};
}

bool IsServiceAllowed(NmtState state, NmtService service) {
  switch (state) {
    case NmtState::kInitialising:
      return false;
    case NmtState::kStopped:
      return service == NmtService::kHeartbeat;
    case NmtState::kPreOperational:
      return service != NmtService::kPdo;
    case NmtState::kOperational:
      return true;
  }
  return false;
}

NmtTransition NmtSlave::Boot() {
  const NmtState from = state_;
  state_ = NmtState::kPreOperational;
  return NmtTransition{from, state_, NmtReset::kApplication, true};
}

std::optional<NmtTransition> NmtSlave::OnCommand(const NmtRequest& request) {
  if (request.node_id != kNmtBroadcast && request.node_id != node_id_)
    return std::nullopt;
  const NmtState from = state_;
  NmtReset reset = NmtReset::kNone;
  switch (request.command) {
    case NmtCommand::kStart:
      state_ = NmtState::kOperational;
      break;
    case NmtCommand::kStop:
      state_ = NmtState::kStopped;
      break;
    case NmtCommand::kEnterPreOperational:
      state_ = NmtState::kPreOperational;
      break;
    case NmtCommand::kResetNode:
      reset = NmtReset::kApplication;
      state_ = NmtState::kPreOperational;
      break;
    case NmtCommand::kResetCommunication:
      reset = NmtReset::kCommunication;
      state_ = NmtState::kPreOperational;
      break;
  }
  return NmtTransition{from, state_, reset, reset != NmtReset::kNone};
}

}  // namespace tvs::protocol::canopen
