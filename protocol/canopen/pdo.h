// CiA 301 process data objects: the mapping-entry and payload codecs (pure functions over the
// object dictionary), and the PDO engine with 4 RPDOs and 4 TPDOs (CiA 301; docs/canopen.md "PDO").
// The engine keeps a working copy of the PDO parameters 0x1400-0x1BFF; the dictionary keeps
// the values SDO clients read. The Node installs write hooks that call OnParameterWrite(),
// which validates a write against the present state and applies it.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "protocol/can_frame.h"
#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

inline constexpr uint8_t kPdoCount = 4;          // RPDO1-4, TPDO1-4 (predefined connection set)
inline constexpr uint8_t kMaxMappedObjects = 8;  // classic CAN: 8 entries, 64 bits
inline constexpr uint8_t kMaxPdoBits = 64;

inline constexpr uint16_t kRpdoCommBase = 0x1400;
inline constexpr uint16_t kRpdoMapBase = 0x1600;
inline constexpr uint16_t kTpdoCommBase = 0x1800;
inline constexpr uint16_t kTpdoMapBase = 0x1A00;

inline constexpr uint32_t kPdoCobIdInvalid = 0x80000000u;   // bit 31: PDO does not exist
inline constexpr uint32_t kPdoCobIdNoRtr = 0x40000000u;     // bit 30: no RTR (TPDO)
inline constexpr uint32_t kPdoCobIdExtended = 0x20000000u;  // bit 29: 29-bit id (unsupported)

/// Predefined connection set: RPDOn = 0x200/0x300/0x400/0x500 + id, TPDOn = 0x180/.../0x480 + id.
constexpr uint32_t DefaultRpdoCanId(uint8_t pdo, uint8_t node_id) {
  return 0x200u + 0x100u * pdo + node_id;
}
constexpr uint32_t DefaultTpdoCanId(uint8_t pdo, uint8_t node_id) {
  return 0x180u + 0x100u * pdo + node_id;
}

/// True for CAN-IDs CiA 301 §7.3.5 reserves (NMT, SDO, heartbeat, LSS...): CANopenNode's
/// CO_IS_RESTRICTED_CAN_ID.
constexpr bool IsRestrictedCanId(uint32_t id) {
  return id <= 0x7F || (id >= 0x101 && id <= 0x180) || (id >= 0x581 && id <= 0x5FF) ||
         (id >= 0x601 && id <= 0x67F) || (id >= 0x6E0 && id <= 0x6FF) || id >= 0x701;
}

enum class PdoDirection : uint8_t { kReceive, kTransmit };

/// One mapping entry `index<<16 | sub<<8 | bits`.
struct PdoMapEntry {
  uint16_t index = 0;
  uint8_t sub = 0;
  uint8_t bits = 0;
  static constexpr PdoMapEntry Decode(uint32_t raw) {
    return PdoMapEntry{static_cast<uint16_t>(raw >> 16),
                       static_cast<uint8_t>(raw >> 8),
                       static_cast<uint8_t>(raw)};
  }
  constexpr uint32_t Encode() const {
    return (static_cast<uint32_t>(index) << 16) | (static_cast<uint32_t>(sub) << 8) | bits;
  }
  /// Dummy entries (index 0x0001-0x0007 = a data type, sub 0) fill RPDO bytes nobody needs.
  constexpr bool is_dummy() const { return index >= 0x0001 && index <= 0x0007 && sub == 0; }
  friend bool operator==(const PdoMapEntry&, const PdoMapEntry&) = default;
};

/// A mapping parameter record (0x1600+n / 0x1A00+n).
struct PdoMapping {
  uint8_t count = 0;                                  // sub 0
  std::array<uint32_t, kMaxMappedObjects> entries{};  // sub 1..8
  friend bool operator==(const PdoMapping&, const PdoMapping&) = default;
};

/// Checks that `raw` may be mapped in `direction`: the object exists, is pdo_mappable, has a
/// fixed size of exactly `bits` (a multiple of 8: granularity 8, byte-aligned), and its access
/// fits the direction (TPDO: readable, not rww; RPDO: writable, not rwr). RPDO dummy entries
/// are accepted if `bits` matches the data type. Error: kNotMappable (0x06040041) for all of
/// these, including an object that does not exist (CANopenNode does the same).
Result<void, SdoAbort> CheckMapEntry(const ObjectDictionary& od,
                                     uint32_t raw,
                                     PdoDirection direction);

/// Checks entries 1..count and returns the mapped length in bytes.
/// Errors: kNotMappable (see CheckMapEntry), kPdoLength (more than 64 bits),
/// kValueTooHigh (count > 8).
Result<uint8_t, SdoAbort> CheckMapping(const ObjectDictionary& od,
                                       const PdoMapping& mapping,
                                       PdoDirection direction);

/// Samples the mapped objects through od.Read() (read hooks run) into a data frame on
/// `can_id`. Errors: CheckMapping's, or a read hook's error (e.g. kHardware for stale data).
Result<CanFrame, SdoAbort> PackPdo(const ObjectDictionary& od,
                                   const PdoMapping& mapping,
                                   uint32_t can_id);

/// The first mapped entry of an RPDO that refused its value, and why.
struct RefusedPdoEntry {
  uint16_t index = 0;
  uint8_t sub = 0;
  SdoAbort abort = SdoAbort::kGeneral;
  friend bool operator==(const RefusedPdoEntry&, const RefusedPdoEntry&) = default;
};

/// Writes `data` to the mapped objects through od.Write() (write hooks run), skipping dummy
/// entries. The caller has checked the length (see PdoEngine::OnFrame): `data` must hold at
/// least the mapped length (GW_CHECK). Every entry is written even if an earlier one fails;
/// returns the first entry refused (kReadOnly, a hook's error...).
Result<void, RefusedPdoEntry> UnpackPdo(ObjectDictionary& od,
                                        const PdoMapping& mapping,
                                        std::span<const uint8_t> data);

/// What became of one received RPDO's writes (PdoEngine::rpdo_writes()): applied in full, or
/// the first entry an object refused (the other entries were still written).
struct RpdoWrite {
  uint8_t rpdo = 0;  // 0-based: 0 = RPDO1 (0x1400/0x1600)
  std::optional<RefusedPdoEntry> refused;
  friend bool operator==(const RpdoWrite&, const RpdoWrite&) = default;
};

/// Communication parameter record (0x1400+n / 0x1800+n).
struct PdoCommParameter {
  uint32_t cob_id = kPdoCobIdInvalid;  // sub 1
  uint8_t transmission_type = 255;     // sub 2
  uint16_t inhibit_time_100us = 0;     // sub 3 (TPDO only)
  uint16_t event_timer_ms = 0;         // sub 5
  uint8_t sync_start = 0;              // sub 6 (TPDO only)
  constexpr bool valid() const { return (cob_id & kPdoCobIdInvalid) == 0; }
  constexpr uint32_t can_id() const { return cob_id & 0x7FF; }
  friend bool operator==(const PdoCommParameter&, const PdoCommParameter&) = default;
};

/// The dictionary rows of 0x1400-0x1403, 0x1600-0x1603, 0x1800-0x1803 and 0x1A00-0x1A03.
/// Table defaults: COB-ID = predefined connection set + node id with bit 31 set (not valid:
/// nothing is mapped), transmission type 255, inhibit/event timer/SYNC start 0. Mapping sub 0
/// has the table default 8, because ObjectDictionary::Build requires sub 0 default == highest
/// sub-index; SetPdoDefaults() puts the real default (the mapped count) in place.
std::span<const OdEntry> PdoParameterEntries();

/// A factory-default PDO (the application's choice, e.g. TPDO1 = statusword).
struct PdoDefault {
  bool valid = false;  // COB-ID bit 31 clear at start-up
  uint8_t transmission_type = 255;
  uint16_t inhibit_time_100us = 0;  // TPDO only
  uint16_t event_timer_ms = 0;
  std::vector<uint32_t> mapping;  // at most 8 entries
};

/// Writes the factory defaults into the dictionary's stored values (local access, no hooks):
/// mapping counts and entries, and bit 31 of each COB-ID; missing entries = not mapped,
/// not valid. Call after ObjectDictionary::RestoreDefaults(), before LoadFromDictionary().
void SetPdoDefaults(ObjectDictionary& od,
                    std::span<const PdoDefault> rpdo,
                    std::span<const PdoDefault> tpdo);

/// What happened to a frame offered to the RPDOs.
enum class RpdoOutcome : uint8_t {
  kNotRpdo,       // no valid RPDO uses this CAN-ID (or an RTR / extended frame)
  kApplied,       // event-driven RPDO: objects written now
  kBuffered,      // synchronous RPDO (types 0-240): written at the next SYNC
  kTooShort,      // DLC below the mapped length: nothing written, EMCY 0x8210
  kTooLong,       // DLC above the mapped length: the first bytes are used, EMCY 0x8220
  kWriteRefused,  // an object refused the value (hook / access); other entries were written
                  // (which one and why: PdoEngine::rpdo_writes())
};

/// The PDO engine of one node. Time comes in as arguments; frames go out into `out`.
/// The Node calls OnFrame/OnSync/Tick only in NMT operational (PDO are not allowed
/// otherwise) and OnEnterOperational on the transition to it.
class PdoEngine {
 public:
  explicit PdoEngine(ObjectDictionary& od) : od_(od) {}

  /// Loads every PDO parameter from the dictionary's stored values (after reset
  /// communication / restore), no validation, timers restarted from `now`. A PDO whose stored
  /// mapping no longer checks out (an application object vanished) is loaded as invalid.
  void LoadFromDictionary(TimePoint now);

  /// Installs write hooks on every PDO parameter row that route to OnParameterWrite();
  /// `now` returns the time of the event being processed (the Node's, not a clock).
  void InstallWriteHooks(std::function<TimePoint()> now);

  /// Validates and applies a write to 0x1400-0x1BFF (call from the dictionary's write hook;
  /// the dictionary has checked size and limits). Errors:
  /// - COB-ID: kInvalidValue for bit 29, bits 28-11, a CAN-ID change while valid, enabling
  ///   with CAN-ID 0, a restricted CAN-ID or no mapped object;
  /// - transmission type: kInvalidValue for 241-251, and 252/253 on an RPDO;
  /// - inhibit time / SYNC start value while the PDO is valid: kInvalidValue;
  /// - mapping while the PDO is valid, or an entry while sub 0 != 0: kDeviceState
  ///   (0x08000022; UNCERTAIN, CANopenNode answers 0x06090030/0x06010000);
  /// - mapping sub 0 = n: kValueTooHigh (n > 8), kNotMappable, kPdoLength;
  /// - mapping entry: kNotMappable;
  /// - kNoSubIndex for anything else.
  Result<void, SdoAbort> OnParameterWrite(uint16_t index,
                                          uint8_t sub,
                                          uint32_t value,
                                          TimePoint now);

  /// Offers a received frame to the RPDOs.
  RpdoOutcome OnFrame(const CanFrame& frame, TimePoint now);

  /// The RPDOs unpacked since ClearRpdoWrites() (by OnFrame: at most one; by OnSync: one per
  /// buffered synchronous RPDO), so the Node can report refused entries (EMCY 0x6320) and
  /// clear the report once the RPDO is applied in full. No heap: a fixed slot per RPDO.
  std::span<const RpdoWrite> rpdo_writes() const {
    return std::span<const RpdoWrite>(rpdo_writes_.data(), rpdo_write_count_);
  }
  void ClearRpdoWrites() { rpdo_write_count_ = 0; }

  /// SYNC: applies buffered synchronous RPDOs, then sends synchronous TPDOs (type 0 with a
  /// pending event; 1-240 every n-th SYNC, first at SYNC start value when the counter is
  /// used; 252 samples for a later RTR).
  void OnSync(std::optional<uint8_t> counter, TimePoint now, std::vector<CanFrame>& out) {
    ApplySyncRpdos();
    SendSyncTpdos(counter, now, out);
  }
  /// OnSync's two halves, for a Node that packs a SYNC's TPDOs later (NodeConfig::
  /// defer_sync_tpdos): the buffered RPDOs apply at the SYNC, the TPDOs sample afterwards.
  void ApplySyncRpdos();
  void SendSyncTpdos(std::optional<uint8_t> counter, TimePoint now, std::vector<CanFrame>& out);

  /// A remote frame for a TPDO that allows RTR (COB-ID bit 30 clear): answers with the
  /// sample of the last SYNC (type 252) or a fresh one. Returns false if no TPDO matches.
  bool OnRemoteRequest(const CanFrame& frame, TimePoint now, std::vector<CanFrame>& out);

  /// A mapped object changed (application, after od.Set): event-driven TPDOs (254/255) that
  /// map it send once the inhibit time allows; type 0 TPDOs send at the next SYNC.
  void NotifyChanged(uint16_t index, uint8_t sub);

  /// Entering operational: every valid event-driven TPDO sends once (CANopenNode does the
  /// same) so the master sees the current values, and event timers restart.
  void OnEnterOperational(TimePoint now);

  /// Sends event-driven TPDOs that are due (pending event past inhibit, or event timer),
  /// and runs RPDO deadline monitoring (RPDO event timer, sub 5: armed by the first frame
  /// received, as in CANopenNode). Returns true if an RPDO timed out at this call (the Node
  /// raises EMCY 0x8250; it clears when no RPDO is timed out any more).
  bool Tick(TimePoint now, std::vector<CanFrame>& out);
  bool AnyRpdoTimedOut() const;
  TimePoint NextDeadline() const;

  const PdoCommParameter& rpdo_comm(uint8_t n) const { return rpdo_[n].comm; }
  const PdoCommParameter& tpdo_comm(uint8_t n) const { return tpdo_[n].comm; }
  const PdoMapping& rpdo_mapping(uint8_t n) const { return rpdo_[n].mapping; }
  const PdoMapping& tpdo_mapping(uint8_t n) const { return tpdo_[n].mapping; }

 private:
  struct Rpdo {
    PdoCommParameter comm;
    PdoMapping mapping;
    uint8_t length = 0;  // mapped bytes
    std::optional<std::array<uint8_t, 8>> sync_buffer;
    TimePoint deadline = TimePoint::max();  // deadline monitoring (event timer)
    bool timed_out = false;
  };
  struct Tpdo {
    PdoCommParameter comm;
    PdoMapping mapping;
    bool event_pending = false;
    std::optional<TimePoint> last_sent;
    TimePoint event_due = TimePoint::max();
    uint8_t sync_count = 0;
    bool sync_started = false;
    std::optional<CanFrame> rtr_sample;  // type 252
  };

  Result<void, SdoAbort> WriteComm(PdoCommParameter& comm,
                                   const PdoMapping& mapping,
                                   PdoDirection dir,
                                   uint8_t sub,
                                   uint32_t value);
  Result<void, SdoAbort> WriteMapping(
      PdoCommParameter& comm, PdoMapping& mapping, PdoDirection dir, uint8_t sub, uint32_t value);
  void Send(Tpdo& t, TimePoint now, std::vector<CanFrame>& out);
  void RestartTpdo(Tpdo& t, TimePoint now);
  TimePoint InhibitEnd(const Tpdo& t) const;

  void Unpack(Rpdo& r, std::span<const uint8_t> data);

  ObjectDictionary& od_;
  std::array<Rpdo, kPdoCount> rpdo_{};
  std::array<Tpdo, kPdoCount> tpdo_{};
  std::array<RpdoWrite, kPdoCount> rpdo_writes_{};
  uint8_t rpdo_write_count_ = 0;
};

}  // namespace tvs::protocol::canopen
