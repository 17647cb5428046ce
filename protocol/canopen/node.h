// The CiA 301 node: NMT slave + SDO endpoint + PDO engine + SYNC consumer + heartbeat
// producer/consumer + EMCY producer + the communication objects 0x1000-0x1FFF, over one
// ObjectDictionary that the application (the CiA 402 drive) extends with its own rows.
// No I/O: frames and time come in through OnFrame/Tick, frames leave through a callback,
// NextDeadline() says when Tick must run next (docs/architecture.md: cores do no I/O).
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "protocol/can_frame.h"
#include "protocol/canopen/emcy.h"
#include "protocol/canopen/heartbeat.h"
#include "protocol/canopen/nmt.h"
#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/pdo.h"
#include "protocol/canopen/sdo_server.h"
#include "protocol/canopen/store.h"
#include "protocol/canopen/sync.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// Identity defaults (0x1018). The vendor ID is deliberately NOT maxon's 0x000000FB
/// (docs/architecture.md "Units and identity": the node never claims maxon's identity): 0x00000000
/// is a placeholder that no CiA member holds. UNCERTAIN: a CiA 302 master treats 0 in 0x1F85 as "do
/// not check"; we use the same value on the slave side until the project gets a real vendor ID.
inline constexpr uint32_t kVendorId = 0x00000000;
inline constexpr uint32_t kProductCode = 0x00000629;     // "LM629"
inline constexpr uint32_t kRevisionNumber = 0x00010000;  // major 1 << 16 | minor 0
inline constexpr uint32_t kDeviceType = 0x00020192;      // CiA 402 profile, type 2 (servo drive)

struct NodeConfig {
  uint8_t node_id = 1;         // 1..127 (GW_CHECK)
  uint32_t serial_number = 0;  // 0x1018 sub 4
  uint16_t heartbeat_ms = 0;   // 0x1017 default (0 = off; EPOS default UNCERTAIN)
  /// Factory-default PDOs (application's choice); missing ones are not mapped, not valid.
  std::vector<PdoDefault> rpdo;
  std::vector<PdoDefault> tpdo;
  /// Which application rows (index >= 0x2000) 0x1010 stores. Default: none.
  std::function<bool(const OdEntry&)> is_storable_application_entry;
  /// SDO server segmented/block transfer timeout (SdoServerConfig::timeout).
  std::chrono::milliseconds sdo_timeout{1000};
  /// A SYNC's synchronous TPDOs are packed at the next FlushSyncTpdos() (or the next SYNC,
  /// Tick, or NMT change) instead of inside OnFrame, so a daemon that reads several frames per
  /// wake-up samples them after the frames that reached it with the SYNC: no TPDO then shows
  /// a state older than a frame already received (python canopen's homing() writes the
  /// controlword, then takes the next TPDO as the answer). Buffered RPDOs still apply at the
  /// SYNC itself.
  bool defer_sync_tpdos = false;
};

/// The standard CAN-IDs a node receives (Node::ReceiveCanIdSet), sorted, without duplicates:
/// NMT, SYNC, SDO, two heartbeat consumers, four RPDOs and four TPDOs (RTR) at most.
struct CanIdSet {
  static constexpr size_t kMax = 16;
  std::array<uint32_t, kMax> ids{};
  uint8_t count = 0;
  const uint32_t* begin() const { return ids.data(); }
  const uint32_t* end() const { return ids.data() + count; }
};

struct NodeCallbacks {
  /// Every frame the node sends (required).
  std::function<void(const CanFrame&)> send;
  /// NMT transitions (also from == to for a repeated command). On reset kApplication the
  /// application parameters have just been restored in the dictionary (stored set, else
  /// defaults): the application re-reads its rows here. kCommunication: 0x1000-0x1FFF only.
  std::function<void(NmtState from, NmtState to, NmtReset reset)> on_nmt;
  /// Heartbeat consumer events (kTimeout: the drive applies its communication-error reaction).
  std::function<void(const HeartbeatEvent&)> on_heartbeat;
  /// Every SYNC accepted (pre-operational and operational), after synchronous PDOs ran.
  std::function<void(std::optional<uint8_t> counter, TimePoint now)> on_sync;
  /// 0x1010 "save": persist `blob` (gateway: tmp + fsync + rename). false -> the SDO write
  /// is aborted with kHardware (0x06060000, CiA 301 for a failed store) and the previously
  /// stored set stays in force. Unset: kept in memory only.
  std::function<bool(std::span<const uint8_t> blob)> on_store;
  /// 0x1011 "load": forget the persisted blob (defaults apply at the next reset). false ->
  /// kHardware (0x06060000), and the stored set stays in force.
  std::function<bool()> on_restore_defaults;
  /// An RPDO entry was refused (w.refused set: the first refusal of an episode, when EMCY
  /// 0x6320 is raised) or that RPDO was applied in full again after refusals (w.refused
  /// empty: the episode ended; 0x6320 clears once no RPDO is in one). For the log.
  std::function<void(const RpdoWrite& w)> on_rpdo_refusal;
};

class Node {
 public:
  /// Builds the dictionary from the communication objects plus `application_parts`.
  /// Errors: the dictionary's OdBuildProblem (e.g. an application row inside 0x1000-0x1FFF
  /// that duplicates one of ours -> kDuplicate).
  static Result<std::unique_ptr<Node>, OdBuildProblem> Create(
      NodeConfig config,
      NodeCallbacks callbacks,
      std::span<const std::span<const OdEntry>> application_parts = {});

  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  /// Before Start(): the blob the gateway read from disk. A refused blob leaves the factory
  /// defaults in force. Errors: see StoreError.
  Result<void, StoreError> LoadStoredParameters(std::span<const uint8_t> blob);

  /// Power-on: resets application and communication, sends the boot-up message, enters
  /// pre-operational.
  void Start(TimePoint now);

  /// With NodeConfig::defer_sync_tpdos: sends the TPDOs of the last SYNC if they are still
  /// due (call after the last frame of a receive batch). Otherwise (and if none is due) a no-op.
  void FlushSyncTpdos(TimePoint now);

  /// Handles one received frame (ignored before Start()). Frames the node sends in response
  /// go out through `send` before it returns.
  void OnFrame(const CanFrame& frame, TimePoint now);
  void Tick(TimePoint now);
  /// When Tick must run next; TimePoint::max() when nothing is scheduled.
  TimePoint NextDeadline() const;

  /// The application changed a (possibly mapped) object: event-driven TPDOs follow.
  void NotifyChanged(uint16_t index, uint8_t sub, TimePoint now);
  /// Raises / clears an error (EMCY, 0x1001, 0x1003); frames go out at once if allowed.
  bool RaiseError(uint16_t code,
                  uint8_t register_bits,
                  TimePoint now,
                  const std::array<uint8_t, 5>& manufacturer = {});
  bool ClearError(uint16_t code, TimePoint now);

  /// The standard CAN-IDs this node wants to receive now, sorted: NMT 0x000, SYNC, SDO
  /// 0x600+id, 0x700+id of each heartbeat-consumer entry in use, every valid RPDO, and every
  /// valid TPDO that accepts RTR. For the gateway's SocketCAN filters; it changes after SDO
  /// writes to 0x1005/0x1016/0x14xx/0x18xx and after resets, so re-read it after OnFrame.
  std::vector<uint32_t> ReceiveCanIds() const;
  /// The same set without a heap allocation (the gateway refreshes its filters after every
  /// receive batch).
  CanIdSet ReceiveCanIdSet() const;

  ObjectDictionary& od() { return od_; }
  const ObjectDictionary& od() const { return od_; }
  NmtState nmt_state() const { return nmt_.state(); }
  uint8_t node_id() const { return config_.node_id; }
  const EmcyProducer& emcy() const { return emcy_; }
  const PdoEngine& pdo() const { return pdo_; }

 private:
  Node(NodeConfig config, NodeCallbacks callbacks, ObjectDictionary od);
  void InstallHooks();
  void HandleTransition(const NmtTransition& t, TimePoint now);
  void ResetApplication();
  void ResetCommunication(TimePoint now);
  void ApplyStored(uint16_t first, uint16_t last);
  std::vector<StoredRecord> CollectStorable() const;
  bool IsStorable(const OdEntry& e) const;
  void OnPdoFrame(const CanFrame& frame, TimePoint now);
  void ReportRpdoWrites();
  /// Sends (if `operational`) or drops the TPDOs of a deferred SYNC.
  void SendDeferredSyncTpdos(bool operational);
  void ApplyCommunicationErrorBehaviour(TimePoint now);
  bool RaiseInternal(uint16_t code,
                     uint8_t register_bits,
                     const std::array<uint8_t, 5>& manufacturer = {});
  bool ClearInternal(uint16_t code);
  void OnHeartbeatEvent(const HeartbeatEvent& ev);
  void Flush(TimePoint now);
  void SendAll();

  NodeConfig config_;
  NodeCallbacks callbacks_;
  ObjectDictionary od_;
  NmtSlave nmt_;
  HeartbeatProducer hb_producer_;
  HeartbeatConsumer hb_consumer_;
  EmcyProducer emcy_;
  SyncConsumer sync_;
  PdoEngine pdo_;
  SdoServer sdo_;
  std::optional<std::vector<StoredRecord>> stored_;
  TimePoint now_{};                              // time of the event being processed (for hooks)
  std::vector<CanFrame> pending_;                // frames produced while processing one event
  std::vector<CanFrame> sending_;                // SendAll's list (capacity kept)
  bool sending_active_ = false;                  // SendAll is running (a re-entrant call)
  std::array<bool, kPdoCount> rpdo_refusing_{};  // RPDO n is in a refusal episode (0x6320)
  struct DeferredSync {
    std::optional<uint8_t> counter;
    TimePoint at{};
  };
  std::optional<DeferredSync> deferred_sync_;  // defer_sync_tpdos: a SYNC whose TPDOs are due
};

}  // namespace tvs::protocol::canopen
