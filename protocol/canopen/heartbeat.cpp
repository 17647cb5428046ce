#include "protocol/canopen/heartbeat.h"

#include <algorithm>
#include <chrono>

namespace tvs::protocol::canopen {

void HeartbeatProducer::SetPeriod(uint16_t period_ms, TimePoint now) {
  period_ms_ = period_ms;
  next_due_ = now + std::chrono::milliseconds(period_ms);
}

void HeartbeatProducer::SendNow(TimePoint now) { next_due_ = now; }

std::optional<CanFrame> HeartbeatProducer::Tick(TimePoint now, uint8_t node_id, NmtState state) {
  if (period_ms_ == 0 || now < next_due_)
    return std::nullopt;
  const auto period = std::chrono::milliseconds(period_ms_);
  // Keep the cadence when Tick runs a little late; restart it after a long stall instead of
  // sending a burst of missed heartbeats.
  next_due_ += period;
  if (next_due_ <= now)
    next_due_ = now + period;
  return EncodeHeartbeat(node_id, state);
}

TimePoint HeartbeatProducer::NextDeadline() const {
  return period_ms_ == 0 ? TimePoint::max() : next_due_;
}

Result<void, SdoAbort> HeartbeatConsumer::SetEntry(uint8_t sub, uint32_t value) {
  if (sub < 1 || sub > kEntries)
    return Unexpected(SdoAbort::kNoSubIndex);
  if ((value & 0xFF000000u) != 0)
    return Unexpected(SdoAbort::kInvalidValue);
  HeartbeatConsumerEntry e{static_cast<uint8_t>(value >> 16), static_cast<uint16_t>(value)};
  if (e.used()) {
    for (uint8_t i = 0; i < kEntries; ++i) {
      if (i + 1 != sub && slots_[i].config.used() && slots_[i].config.node_id == e.node_id) {
        return Unexpected(SdoAbort::kParameterIncompatible);
      }
    }
  }
  Slot& s = slots_[sub - 1];
  s.config = e;
  s.watch = Watch::kWaiting;
  return {};
}

uint32_t HeartbeatConsumer::entry(uint8_t sub) const {
  if (sub < 1 || sub > kEntries)
    return 0;
  return slots_[sub - 1].config.Encode();
}

std::optional<HeartbeatEvent> HeartbeatConsumer::OnMessage(const ErrorControlMessage& message,
                                                           TimePoint now) {
  for (uint8_t i = 0; i < kEntries; ++i) {
    Slot& s = slots_[i];
    if (!s.config.used() || s.config.node_id != message.node_id)
      continue;
    HeartbeatEvent ev{
        static_cast<uint8_t>(i + 1), message.node_id, HeartbeatEventKind::kStarted, message.state};
    s.last_state = message.state;
    if (message.state == NmtState::kInitialising) {
      s.watch = Watch::kWaiting;
      ev.kind = HeartbeatEventKind::kBootUp;
      return ev;
    }
    const Watch before = s.watch;
    s.watch = Watch::kActive;
    s.deadline = now + std::chrono::milliseconds(s.config.time_ms);
    if (before == Watch::kWaiting)
      return ev;
    if (before == Watch::kTimedOut) {
      ev.kind = HeartbeatEventKind::kResumed;
      return ev;
    }
    return std::nullopt;
  }
  return std::nullopt;
}

void HeartbeatConsumer::Tick(TimePoint now, std::vector<HeartbeatEvent>& events) {
  for (uint8_t i = 0; i < kEntries; ++i) {
    Slot& s = slots_[i];
    if (s.config.used() && s.watch == Watch::kActive && now >= s.deadline) {
      s.watch = Watch::kTimedOut;
      events.push_back(HeartbeatEvent{static_cast<uint8_t>(i + 1),
                                      s.config.node_id,
                                      HeartbeatEventKind::kTimeout,
                                      s.last_state});
    }
  }
}

bool HeartbeatConsumer::AnyTimedOut() const {
  return std::any_of(slots_.begin(), slots_.end(), [](const Slot& s) {
    return s.config.used() && s.watch == Watch::kTimedOut;
  });
}

TimePoint HeartbeatConsumer::NextDeadline() const {
  TimePoint next = TimePoint::max();
  for (const Slot& s : slots_) {
    if (s.config.used() && s.watch == Watch::kActive)
      next = std::min(next, s.deadline);
  }
  return next;
}

void HeartbeatConsumer::Disarm() {
  for (Slot& s : slots_)
    s.watch = Watch::kWaiting;
}

}  // namespace tvs::protocol::canopen
