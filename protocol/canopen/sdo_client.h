// The SDO client (CiA 301 v4.2 §7.2.4; the master side of sdo_server.h): one client channel
// talking to one server on the default COB-IDs 0x600+id (requests) / 0x580+id (responses),
// with expedited, segmented and block upload and download.
//
// Cores do no I/O (docs/architecture.md: cores do no I/O): a transfer is started with
// StartUpload()/StartDownload(), received frames and the current time are pushed in with OnFrame()
// and Tick(), request frames leave through the sink given at construction. The outcome is polled
// with result() (or TakeResult()) once done() is true; an optional completion callback fires at the
// same moment.
//
// Behaviour choices (docs/tvsctl.md "SDO client"):
// - Downloads of 1..4 bytes are expedited with the size indicated (0x2F/0x2B/0x27/0x23);
//   longer (and empty) values are segmented with the size indicated (0x21).
// - The timeout (default 1000 ms) runs from the last request sent: when no answer arrived in
//   time, Tick() sends abort kTimeout (0x05040000) to the server and the transfer ends with
//   kTimeout locally.
// - A server abort ends the transfer with the server's code; nothing is sent back.
// - A segment answer with the wrong toggle bit ends the transfer with kToggleBit, and the
//   client sends that abort. A response that does not fit the state (wrong command
//   specifier) ends it with kUnknownCommand, likewise sent. An initiate response naming
//   another index/sub-index ends it with kParameterIncompatible (0x06040043, the code
//   CANopenNode's client uses for this), likewise sent.
// - A segmented upload whose byte count differs from the indicated size ends with
//   kTypeMismatch (0x06070010), sent to the server.
// - Block transfers (CiA 301 §7.2.4.3.9-16) are used only when asked for
//   (StartBlockUpload/StartBlockDownload): the client always announces CRC support and
//   checks the CRC when the server supports it too (mismatch: kCrcError, sent). Block
//   download sends each sub-block into the sink at once and repeats from the server's
//   ackseq; a block size of 0 or above 127 is kInvalidBlockSize. Block upload acks the last
//   segment received in sequence (out-of-sequence segments are dropped, the server repeats),
//   with protocol switch threshold 0 (the server must not switch; if it does, the plain
//   upload answer is handled as such).
// - Frames that are not on 0x580+id, are extended/RTR, or have DLC != 8 are ignored; frames
//   arriving while idle are ignored (a late answer to a transfer that already timed out).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "protocol/can_frame.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/sdo_codec.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// What the client waits for next (named like SdoServerState).
enum class SdoClientState : uint8_t {
  kIdle,                       // no transfer running (done() tells whether a result waits)
  kUploadInitiateResp,         // sent 0x40, waiting for 0x4x / abort
  kUploadSegmentResp,          // sent 0x60/0x70, waiting for the segment
  kDownloadInitiateResp,       // sent 0x2x, waiting for 0x60
  kDownloadSegmentResp,        // sent a segment, waiting for 0x20/0x30
  kBlockDownloadInitiateResp,  // sent 0xC6, waiting for 0xA4/0xA0
  kBlockDownloadAck,           // sent a sub-block, waiting for 0xA2
  kBlockDownloadEndResp,       // sent 0xC1|n<<2, waiting for 0xA1
  kBlockUploadInitiateResp,    // sent 0xA4, waiting for 0xC6/0xC4 (or a plain 0x4x)
  kBlockUploadSubBlock,        // sent 0xA3 or an ack, receiving segments
  kBlockUploadEnd,             // acked the last segment, waiting for 0xC1|n<<2
};

struct SdoClientConfig {
  uint8_t node_id = 1;  // the server's node-ID, 1..127
  /// Time the server may take to answer each request. 1000 ms: the SDO server's own
  /// default, and above every EPOS answer time reported (~15 ms, as python canopen users report).
  std::chrono::milliseconds timeout{1000};
};

/// The outcome of one transfer: the uploaded bytes (empty for a download), or the abort code
/// that ended it (the server's, or kTimeout / kToggleBit / kUnknownCommand /
/// kParameterIncompatible / kTypeMismatch detected here).
using SdoTransferResult = Result<std::vector<uint8_t>, SdoAbort>;

class SdoClient {
 public:
  using Sink = std::function<void(const CanFrame&)>;
  using Completion = std::function<void(const SdoTransferResult&)>;

  SdoClient(SdoClientConfig config, Sink sink);

  /// Starts reading (index, sub). Precondition (GW_CHECK): !busy().
  void StartUpload(uint16_t index, uint8_t sub, TimePoint now);
  /// Starts writing `data` to (index, sub). Precondition (GW_CHECK): !busy().
  void StartDownload(uint16_t index, uint8_t sub, std::span<const uint8_t> data, TimePoint now);

  /// Starts a block upload of (index, sub) asking for `block_size` (1..127) segments per
  /// sub-block. Precondition (GW_CHECK): !busy(), block_size 1..127.
  void StartBlockUpload(uint16_t index, uint8_t sub, TimePoint now, uint8_t block_size = 127);
  /// Starts a block download of `data`. Precondition (GW_CHECK): !busy().
  void StartBlockDownload(uint16_t index,
                          uint8_t sub,
                          std::span<const uint8_t> data,
                          TimePoint now);

  /// Handles one received frame.
  /// @returns true if it was this server's SDO response (consumed, even if it was not expected).
  bool OnFrame(const CanFrame& frame, TimePoint now);
  /// Ends a transfer whose answer is overdue: sends abort kTimeout, result kTimeout.
  void Tick(TimePoint now);
  /// When Tick() must run next, or nullopt when idle.
  std::optional<TimePoint> NextDeadline() const;

  /// Ends the running transfer with `code` and sends that abort (no-op when idle).
  void Abort(SdoAbort code);

  bool busy() const { return state_ != SdoClientState::kIdle; }
  /// True when a transfer has finished and its result has not been taken yet.
  bool done() const { return result_.has_value(); }
  /// The finished transfer's result; nullopt while running or after TakeResult().
  const std::optional<SdoTransferResult>& result() const { return result_; }
  std::optional<SdoTransferResult> TakeResult();
  /// Called once per finished transfer, just after result() is set.
  void set_completion(Completion completion) { completion_ = std::move(completion); }

  SdoClientState state() const { return state_; }
  uint8_t node_id() const { return config_.node_id; }
  uint16_t index() const { return index_; }
  uint8_t sub() const { return sub_; }
  const SdoClientConfig& config() const { return config_; }
  void set_timeout(std::chrono::milliseconds timeout) { config_.timeout = timeout; }

 private:
  void Send(const SdoRequest& request, TimePoint now);
  void Finish(SdoTransferResult result);
  void Fail(SdoAbort code, bool send_abort);
  void SendNextDownloadSegment(TimePoint now);
  void OnUploadInitiate(const SdoUploadInitiateResp& m, TimePoint now);
  void OnUploadSegment(const SdoUploadSegmentResp& m, TimePoint now);
  void OnDownloadInitiate(const SdoDownloadInitiateResp& m, TimePoint now);
  void OnDownloadSegment(const SdoDownloadSegmentResp& m, TimePoint now);
  void OnBlockDownloadInitiate(const SdoBlockDownloadInitiateResp& m, TimePoint now);
  void OnBlockDownloadAck(const SdoBlockAck& m, TimePoint now);
  void SendSubBlock(TimePoint now);
  void OnBlockUploadInitiate(const SdoBlockUploadInitiateResp& m, TimePoint now);
  void OnBlockUploadSegment(const CanFrame& frame, TimePoint now);
  void OnBlockUploadEnd(const SdoBlockUploadEndReq& m, TimePoint now);

  SdoClientConfig config_;
  Sink sink_;
  Completion completion_;

  SdoClientState state_ = SdoClientState::kIdle;
  TimePoint deadline_{};
  uint16_t index_ = 0;
  uint8_t sub_ = 0;
  std::vector<uint8_t> buffer_;  // upload: received so far; download: the value to send
  size_t offset_ = 0;            // download: bytes of buffer_ sent
  bool toggle_ = false;          // toggle of the segment request in flight
  bool size_indicated_ = false;  // upload: the server gave the size
  uint32_t size_ = 0;
  bool last_sent_ = false;      // download: the segment in flight has c = 1
  bool crc_ = false;            // block: both sides use the CRC
  uint8_t block_size_ = 0;      // block: segments per sub-block
  size_t sub_block_start_ = 0;  // block download: offset of the sub-block in flight
  uint8_t sent_ = 0;            // block download: segments in the sub-block in flight
  uint8_t seqno_ = 0;           // block upload: last segment received in sequence
  std::optional<SdoTransferResult> result_;
};

}  // namespace tvs::protocol::canopen
