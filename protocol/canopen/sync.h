// CiA 301 SYNC consumer: COB-ID 0x1005, counter overflow 0x1019, cycle period 0x1006 for a
// SYNC timeout (CiA 301 0x1005-0x1007). This node never produces SYNC.
#pragma once

#include <cstdint>
#include <optional>

#include "protocol/can_frame.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

inline constexpr uint32_t kDefaultSyncCobId = 0x080;

/// `080#` without counter, `080#01` with counter 1.
CanFrame EncodeSync(uint32_t cob_id, std::optional<uint8_t> counter);

/// A received SYNC. `counter` is set when the frame carried the counter byte.
struct SyncEvent {
  std::optional<uint8_t> counter;
  friend bool operator==(const SyncEvent&, const SyncEvent&) = default;
};

/// What OnFrame saw.
enum class SyncError : uint8_t {
  kNotSync,      // another COB-ID (not an error: the frame is for someone else)
  kWrongLength,  // DLC does not match 0x1019 (0 -> DLC 0, else DLC 1): EMCY 0x8240
};

class SyncConsumer {
 public:
  /// Reset communication: 0x1005, 0x1006, 0x1019 back to the stored values.
  void ResetCommunication(uint32_t cob_id, uint32_t cycle_period_us, uint8_t counter_overflow);

  /// 0x1005. Errors: kInvalidValue for bit 30 (SYNC producer: not supported), bit 29
  /// (29-bit frames) or bits 28-11 set.
  Result<void, SdoAbort> SetCobId(uint32_t cob_id);
  uint32_t cob_id() const { return cob_id_; }

  /// 0x1006 (µs, 0 = no timeout supervision). The timeout is 1.5 cycles after the last SYNC
  /// (CANopenNode's rule), supervised only after the first SYNC was seen.
  void SetCyclePeriod(uint32_t period_us, TimePoint now);
  uint32_t cycle_period_us() const { return cycle_period_us_; }

  /// 0x1019. Errors: kInvalidValue for 1 or 241..255 (reserved), kDeviceState if the cycle
  /// period 0x1006 is not 0 (CiA 301 §7.5.2.22: only writable while SYNC is not produced;
  /// we apply it to the consumer, as CANopenNode does).
  Result<void, SdoAbort> SetCounterOverflow(uint8_t value);
  uint8_t counter_overflow() const { return counter_overflow_; }

  /// Feeds a frame. Returns the SYNC event, or why it is not one. A kWrongLength frame is
  /// not treated as a SYNC; the caller signals EMCY 0x8240. A counter byte of 0 or above
  /// 0x1019 gives a SYNC without counter (our choice: the SYNC still happened).
  Result<SyncEvent, SyncError> OnFrame(const CanFrame& frame, TimePoint now);

  /// True once when the SYNC timeout has passed (the caller raises EMCY 0x8100); the next
  /// SYNC clears the timeout (the caller clears the EMCY when `timed_out()` turns false).
  bool Tick(TimePoint now);
  bool timed_out() const { return timed_out_; }
  TimePoint NextDeadline() const;

 private:
  uint32_t cob_id_ = kDefaultSyncCobId;
  uint32_t cycle_period_us_ = 0;
  uint8_t counter_overflow_ = 0;
  std::optional<TimePoint> last_sync_;
  bool timed_out_ = false;
};

}  // namespace tvs::protocol::canopen
