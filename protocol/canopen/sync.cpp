#include "protocol/canopen/sync.h"

#include <chrono>

namespace tvs::protocol::canopen {

CanFrame EncodeSync(uint32_t cob_id, std::optional<uint8_t> counter) {
  CanFrame f;
  f.id = cob_id & kMaxStandardId;
  if (counter) {
    f.len = 1;
    f.data[0] = *counter;
  }
  return f;
}

void SyncConsumer::ResetCommunication(uint32_t cob_id,
                                      uint32_t cycle_period_us,
                                      uint8_t counter_overflow) {
  cob_id_ = cob_id;
  cycle_period_us_ = cycle_period_us;
  counter_overflow_ = counter_overflow;
  last_sync_.reset();
  timed_out_ = false;
}

Result<void, SdoAbort> SyncConsumer::SetCobId(uint32_t cob_id) {
  if ((cob_id & 0x7FFFF800u) != 0)
    return Unexpected(SdoAbort::kInvalidValue);
  cob_id_ = cob_id;
  return {};
}

void SyncConsumer::SetCyclePeriod(uint32_t period_us, TimePoint now) {
  cycle_period_us_ = period_us;
  if (last_sync_)
    last_sync_ = now;
  timed_out_ = false;
}

Result<void, SdoAbort> SyncConsumer::SetCounterOverflow(uint8_t value) {
  if (value == 1 || value > 240)
    return Unexpected(SdoAbort::kInvalidValue);
  if (cycle_period_us_ != 0)
    return Unexpected(SdoAbort::kDeviceState);
  counter_overflow_ = value;
  return {};
}

Result<SyncEvent, SyncError> SyncConsumer::OnFrame(const CanFrame& frame, TimePoint now) {
  if (frame.extended || frame.rtr || frame.id != (cob_id_ & kMaxStandardId)) {
    return Unexpected(SyncError::kNotSync);
  }
  const uint8_t expected_len = counter_overflow_ == 0 ? 0 : 1;
  if (frame.len != expected_len)
    return Unexpected(SyncError::kWrongLength);
  last_sync_ = now;
  timed_out_ = false;
  if (expected_len == 0)
    return SyncEvent{};
  const uint8_t counter = frame.data[0];
  if (counter == 0 || counter > counter_overflow_)
    return SyncEvent{};
  return SyncEvent{counter};
}

bool SyncConsumer::Tick(TimePoint now) {
  if (timed_out_ || cycle_period_us_ == 0 || !last_sync_)
    return false;
  if (now < NextDeadline())
    return false;
  timed_out_ = true;
  return true;
}

TimePoint SyncConsumer::NextDeadline() const {
  if (timed_out_ || cycle_period_us_ == 0 || !last_sync_)
    return TimePoint::max();
  return *last_sync_ + std::chrono::microseconds(cycle_period_us_ + cycle_period_us_ / 2);
}

}  // namespace tvs::protocol::canopen
