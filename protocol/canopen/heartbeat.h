// CiA 301 heartbeat producer (0x1017) and consumer (0x1016).
// Time is passed in; nothing here reads a clock.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "protocol/can_frame.h"
#include "protocol/canopen/nmt.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// Sends `0x700+id#<state>` every 0x1017 ms.
///
/// Choices (docs/canopen.md "Node"): the first heartbeat goes out one period after the boot-up
/// message (or after 0x1017 is written); on an NMT state change caused by a command the
/// heartbeat goes out at once and the period restarts from there (as CANopenNode does), so a
/// master sees the new state without waiting a whole period.
class HeartbeatProducer {
 public:
  /// Sets 0x1017 (0 = off); the next heartbeat is due at now + period.
  void SetPeriod(uint16_t period_ms, TimePoint now);
  uint16_t period_ms() const { return period_ms_; }

  /// Makes the next Tick send at once (NMT state change). No-op when the producer is off.
  void SendNow(TimePoint now);

  /// Returns the heartbeat frame when one is due at `now`.
  std::optional<CanFrame> Tick(TimePoint now, uint8_t node_id, NmtState state);

  /// When Tick must run next; TimePoint::max() when off.
  TimePoint NextDeadline() const;

 private:
  uint16_t period_ms_ = 0;
  TimePoint next_due_{};
};

/// 0x1016 sub-index value: bits 23-16 node id, bits 15-0 time in ms (CiA 301 §7.5.2.20).
struct HeartbeatConsumerEntry {
  uint8_t node_id = 0;
  uint16_t time_ms = 0;
  constexpr bool used() const { return node_id != 0 && time_ms != 0; }
  constexpr uint32_t Encode() const {
    return (static_cast<uint32_t>(node_id) << 16) | static_cast<uint32_t>(time_ms);
  }
  friend bool operator==(const HeartbeatConsumerEntry&, const HeartbeatConsumerEntry&) = default;
};

/// What a consumer entry reports to the application (the CiA 402 drive reacts to kTimeout).
enum class HeartbeatEventKind : uint8_t {
  kStarted,  // first heartbeat of a monitored node: monitoring begins
  kTimeout,  // no heartbeat within time_ms: EMCY 0x8130 is raised by the Node
  kResumed,  // a heartbeat after a timeout: the entry is re-armed
  kBootUp,   // the monitored node sent a boot-up message (it was reset): monitoring pauses
             // until its next heartbeat
};

struct HeartbeatEvent {
  uint8_t sub = 0;  // 0x1016 sub-index of the entry
  uint8_t node_id = 0;
  HeartbeatEventKind kind = HeartbeatEventKind::kStarted;
  NmtState state = NmtState::kInitialising;  // last state received from that node
  friend bool operator==(const HeartbeatEvent&, const HeartbeatEvent&) = default;
};

/// Watches up to kEntries other nodes' heartbeats. An entry is armed by the first heartbeat
/// received after it is configured (not at configuration time, as CANopenNode does), so a
/// master that boots after this node does not cause a timeout.
class HeartbeatConsumer {
 public:
  static constexpr uint8_t kEntries = 2;  // EPOS4 has two entries (EPOS4 firmware spec)

  /// Writes 0x1016 sub `sub`. Errors: kNoSubIndex (sub not 1..kEntries), kInvalidValue
  /// (reserved bits 31-24 set), kParameterIncompatible (another used entry watches the same
  /// node, CiA 301 §7.5.2.20).
  Result<void, SdoAbort> SetEntry(uint8_t sub, uint32_t value);
  /// Reads 0x1016 sub `sub` (1..kEntries), 0 for out-of-range subs.
  uint32_t entry(uint8_t sub) const;

  /// Feeds a received heartbeat / boot-up message; returns the event it causes, if any.
  std::optional<HeartbeatEvent> OnMessage(const ErrorControlMessage& message, TimePoint now);

  /// Appends the timeouts reached at `now` to `events`.
  void Tick(TimePoint now, std::vector<HeartbeatEvent>& events);

  /// True while at least one entry is timed out (the Node keeps EMCY 0x8130 active).
  bool AnyTimedOut() const;

  /// The earliest timeout of an armed entry; TimePoint::max() when none.
  TimePoint NextDeadline() const;

  /// Reset communication: every entry back to "waiting for the first heartbeat".
  void Disarm();

 private:
  enum class Watch : uint8_t { kWaiting, kActive, kTimedOut };
  struct Slot {
    HeartbeatConsumerEntry config;
    Watch watch = Watch::kWaiting;
    NmtState last_state = NmtState::kInitialising;
    TimePoint deadline{};
  };
  std::array<Slot, kEntries> slots_{};
};

}  // namespace tvs::protocol::canopen
