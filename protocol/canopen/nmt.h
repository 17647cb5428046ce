// CiA 301 network management: the NMT command, boot-up and heartbeat codecs (pure functions),
// and the NMT slave state machine (CiA 301 §7.3.2). No I/O: the state machine takes
// decoded commands and says what the node has to do; the Node (node.h) performs it.
#pragma once

#include <cstdint>
#include <optional>

#include "protocol/can_frame.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// NMT states with their heartbeat byte (CiA 301 §7.2.8.3.2.2). kInitialising's byte 0x00 is
/// the boot-up message.
enum class NmtState : uint8_t {
  kInitialising = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};

/// NMT command specifiers (byte 0 of a COB-ID 0x000 frame).
enum class NmtCommand : uint8_t {
  kStart = 0x01,                // start remote node -> operational
  kStop = 0x02,                 // stop remote node -> stopped
  kEnterPreOperational = 0x80,  // -> pre-operational
  kResetNode = 0x81,            // reset application, then communication
  kResetCommunication = 0x82,   // reset communication objects 0x1000-0x1FFF
};

inline constexpr uint32_t kNmtCobId = 0x000;
inline constexpr uint32_t kErrorControlCobIdBase = 0x700;  // boot-up / heartbeat: 0x700 + id
inline constexpr uint8_t kNmtBroadcast = 0;                // node id 0 addresses every node
inline constexpr uint8_t kMinNodeId = 1;
inline constexpr uint8_t kMaxNodeId = 127;

constexpr bool IsValidNodeId(uint8_t id) { return id >= kMinNodeId && id <= kMaxNodeId; }

/// A decoded NMT command frame.
struct NmtRequest {
  NmtCommand command = NmtCommand::kStart;
  uint8_t node_id = 0;  // 0 = broadcast
  friend bool operator==(const NmtRequest&, const NmtRequest&) = default;
};

/// Why a frame is not a valid NMT command / error-control message.
enum class NmtDecodeError : uint8_t {
  kWrongCobId,      // not 0x000 (command) / not 0x701..0x77F (error control)
  kWrongLength,     // NMT command DLC != 2, error-control DLC != 1
  kRemoteFrame,     // RTR frame (node guarding request: not supported)
  kUnknownCommand,  // command specifier not in NmtCommand
  kBadNodeId,       // addressed node id above 127
  kUnknownState,    // error-control byte (bit 7 masked) not a NmtState value
};

/// `000#0105` for (kStart, 5). `node_id` 0 = broadcast.
CanFrame EncodeNmtCommand(NmtCommand command, uint8_t node_id);

/// Decodes a frame on COB-ID 0x000. Errors: see NmtDecodeError (kWrongCobId, kRemoteFrame,
/// kWrongLength, kUnknownCommand, kBadNodeId).
Result<NmtRequest, NmtDecodeError> DecodeNmtCommand(const CanFrame& frame);

/// Boot-up message: `705#00` for node 5.
CanFrame EncodeBootUp(uint8_t node_id);

/// Heartbeat: `705#05` (operational), `705#7F` (pre-operational), `705#04` (stopped).
CanFrame EncodeHeartbeat(uint8_t node_id, NmtState state);

/// A decoded heartbeat or boot-up message of another node.
struct ErrorControlMessage {
  uint8_t node_id = 0;
  NmtState state = NmtState::kInitialising;  // kInitialising = boot-up
  friend bool operator==(const ErrorControlMessage&, const ErrorControlMessage&) = default;
};

/// Decodes a frame on 0x701..0x77F. Bit 7 (the node-guarding toggle) is ignored.
/// Errors: kWrongCobId, kRemoteFrame, kWrongLength, kUnknownState.
Result<ErrorControlMessage, NmtDecodeError> DecodeErrorControl(const CanFrame& frame);

/// The services CiA 301 §7.3.2.2 (table 93) attaches to NMT states.
enum class NmtService : uint8_t { kSdo, kPdo, kSync, kEmcy, kHeartbeat };

/// Whether `service` may run in `state`: SDO/SYNC/EMCY in pre-operational and operational,
/// PDO only in operational, heartbeat in every state but initialising (boot-up goes out
/// instead).
bool IsServiceAllowed(NmtState state, NmtService service);

/// What a reset asks the node to restore.
enum class NmtReset : uint8_t {
  kNone,
  kCommunication,  // 0x1000-0x1FFF back to the stored set
  kApplication,    // reset node: application parameters (0x2000-0x9FFF), then communication
};

/// The outcome of one NMT event, for the Node to act on.
struct NmtTransition {
  NmtState from = NmtState::kInitialising;
  NmtState to = NmtState::kInitialising;
  NmtReset reset = NmtReset::kNone;  // performed before the boot-up message
  bool send_boot_up = false;         // true after power-on and every reset
  friend bool operator==(const NmtTransition&, const NmtTransition&) = default;
};

/// The NMT slave state machine of one node.
///
/// Power-on (Boot) and both resets go initialising -> boot-up message -> pre-operational in
/// one step (CiA 301: the node enters pre-operational by itself; 0x1F80
/// auto-start is not implemented). A command for another node id is ignored; a command that
/// does not change the state (start while operational) still reports a transition with
/// from == to, so the caller can ignore it or not.
class NmtSlave {
 public:
  explicit NmtSlave(uint8_t node_id) : node_id_(node_id) {}

  uint8_t node_id() const { return node_id_; }
  NmtState state() const { return state_; }

  /// Power-on: initialising -> pre-operational, reset kApplication, boot-up message.
  NmtTransition Boot();

  /// Applies a decoded command. Returns nullopt when the command is addressed to another node.
  std::optional<NmtTransition> OnCommand(const NmtRequest& request);

 private:
  uint8_t node_id_;
  NmtState state_ = NmtState::kInitialising;
};

}  // namespace tvs::protocol::canopen
