#include "gateway/drive/axis.h"

#include "lm629/operations.h"

namespace tvs::gateway {

namespace {
constexpr size_t kTelemetryReplyBytes = 1 + 2 + 4 + 4 + 4;  // status, sigs, rp, dp, dv
}  // namespace

lm629::BusBatch MakeTelemetryBatch() {
  lm629::BusBatch b = lm629::MakeReadStatusBatch();
  b.Append(lm629::MakeReadBatch(lm629::Lm629Command::kReadSignals));
  b.Append(lm629::MakeReadBatch(lm629::Lm629Command::kReadRealPosition));
  b.Append(lm629::MakeReadBatch(lm629::Lm629Command::kReadDesiredPosition));
  b.Append(lm629::MakeReadBatch(lm629::Lm629Command::kReadDesiredVelocity));
  return b;
}

Result<AxisTelemetry, lm629::Lm629Error> DecodeTelemetryReply(std::span<const uint8_t> reply) {
  if (reply.size() != kTelemetryReplyBytes)
    return Unexpected(lm629::Lm629Error::kProtocolError);
  AxisTelemetry t;
  t.status = reply[0];
  GW_TRY_ASSIGN(const lm629::Signals sigs, lm629::DecodeSignalsReply(reply.subspan(1, 2)));
  t.signals = sigs.Encode();
  GW_TRY_ASSIGN(t.real_position_counts, lm629::DecodePositionReply(reply.subspan(3, 4)));
  GW_TRY_ASSIGN(t.desired_position_counts, lm629::DecodePositionReply(reply.subspan(7, 4)));
  GW_TRY_ASSIGN(t.desired_velocity_word, lm629::DecodeDesiredVelocityReply(reply.subspan(11, 4)));
  return t;
}

}  // namespace tvs::gateway
