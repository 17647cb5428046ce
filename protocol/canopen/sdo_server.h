// The SDO server (CiA 301 v4.2 §7.2.4; CANopenNode 301/CO_SDOserver.h is the model): one
// server channel on the default COB-IDs 0x600+id / 0x580+id, serving the ObjectDictionary
// with expedited, segmented and block transfers in both directions.
//
// Cores do no I/O (docs/architecture.md): frames and the current time are pushed in through
// OnFrame() and Tick(); response frames leave through the sink given at construction.
//
// Behaviour choices (docs/canopen.md "SDO server"):
// - Only frames with DLC 8 are served (CiA 301 §7.2.4.3 defines SDO frames as 8 bytes;
//   CANopenNode accepts nothing else). Other frames on 0x600+id are dropped without an answer.
// - A new initiate request in the middle of a transfer abandons the old transfer silently and
//   starts the new one (CANopenNode behaviour). A client abort ends the transfer, no answer.
// - A segment or block message that does not fit the current state is answered with abort
//   kUnknownCommand (0x05040001), and the server returns to idle.
// - Aborts carry the index/sub-index of the transfer in progress; in idle, those of the frame.
// - Uploads of 1..4 bytes are expedited; empty values and values over 4 bytes are segmented.
// - Expedited download without size (0x22): fixed-size objects take their own size;
//   VISIBLE_STRING takes the bytes before the first NUL; OCTET_STRING/DOMAIN take all 4.
// - Segmented/block download whose transferred byte count differs from the indicated size:
//   abort kTypeMismatch (0x06070010). Larger than the object can hold: kLengthTooHigh,
//   checked at initiate when the size is indicated, else as soon as the data exceeds it.
// - Block download: the server always supports CRC (sc = 1); the CRC is checked only if the
//   client announced it too (cc = 1). A segment with an unexpected seqno is dropped; the
//   sub-block's ack (sent on seqno >= blksize or on the last segment) reports the last
//   segment received in sequence, so the client repeats from there.
// - Block upload: the whole sub-block is emitted into the sink at once (the gateway's CAN tx
//   queue paces it). A protocol switch threshold > 0 with data no longer than it switches to
//   an expedited/segmented upload, as CiA 301 allows.
// - SDO timeout: while a segmented or block transfer waits for the client for longer than
//   `timeout` (default 1000 ms, measured from the last frame of the transfer), Tick() sends
//   abort kTimeout (0x05040000) and returns to idle.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>

#include "protocol/can_frame.h"
#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/sdo_codec.h"
#include "protocol/canopen/time.h"

namespace tvs::protocol::canopen {

/// States, named as in CANopenNode's CO_SDO_state_t (what the server waits for next).
enum class SdoServerState : uint8_t {
  kIdle,
  kDownloadSegmentReq,     // segmented download: next download segment
  kUploadSegmentReq,       // segmented upload: next upload segment request
  kDownloadBlockSubBlock,  // block download: segments of the current sub-block
  kDownloadBlockEndReq,    // block download: end block download request
  kUploadBlockStartReq,    // block upload: start (0xA3) after our initiate response
  kUploadBlockAck,         // block upload: the client's ack of the sub-block we sent
  kUploadBlockEndResp,     // block upload: the client's answer to our end message
};

struct SdoServerConfig {
  uint8_t node_id = 1;  // 1..127
  /// Time the client may take between two frames of a segmented/block transfer.
  /// 1000 ms: generous against python-canopen (0.3 s per response) and ros2_canopen (20 ms),
  /// which both wait less on their side, so a live client never trips it.
  std::chrono::milliseconds timeout{1000};
  /// Segments per sub-block the server asks for in a block download (1..127).
  uint8_t block_size = kSdoMaxBlockSize;
};

class SdoServer {
 public:
  using Sink = std::function<void(const CanFrame&)>;

  /// `od` must outlive the server. `sink` receives every frame the server sends.
  SdoServer(ObjectDictionary& od, SdoServerConfig config, Sink sink);

  /// Handles one received frame.
  /// @returns false if the frame is not for this server (not 0x600+id, extended or RTR), so
  /// the caller may offer it elsewhere; true if it was consumed (answered or dropped).
  bool OnFrame(const CanFrame& frame, TimePoint now);

  /// Sends the timeout abort if a transfer has waited longer than config.timeout.
  void Tick(TimePoint now);

  /// When Tick() must run next: the running transfer's timeout, or nullopt when idle.
  std::optional<TimePoint> NextDeadline() const;

  /// Drops any transfer without sending anything (NMT reset, entering Stopped).
  void Reset();

  /// Changes the node-ID (LSS, reset communication); any transfer is dropped.
  void set_node_id(uint8_t node_id);
  uint8_t node_id() const { return config_.node_id; }
  uint32_t request_cob_id() const { return SdoRequestCobId(config_.node_id); }
  uint32_t response_cob_id() const { return SdoResponseCobId(config_.node_id); }
  SdoServerState state() const { return state_; }

 private:
  void Send(const SdoResponse& response);
  void Abort(uint16_t index, uint8_t sub, SdoAbort code);
  void AbortTransfer(SdoAbort code) { Abort(index_, sub_, code); }

  void OnDownloadInitiate(const SdoDownloadInitiateReq& m);
  void OnDownloadSegment(const SdoDownloadSegmentReq& m);
  void OnUploadInitiate(const SdoUploadInitiateReq& m);
  void OnUploadSegment(const SdoUploadSegmentReq& m);
  void OnBlockDownloadInitiate(const SdoBlockDownloadInitiateReq& m);
  void OnBlockSegment(const CanFrame& frame);
  void OnBlockDownloadEnd(const SdoBlockDownloadEndReq& m);
  void OnBlockUploadInitiate(const SdoBlockUploadInitiateReq& m);
  void OnBlockUploadAck(const SdoBlockAck& m);
  void SendUploadInitiate();  // expedited or segmented response for buffer_
  void SendSubBlock();
  /// Checks that (index, sub) exists and is writable, and that `size` (if indicated) fits.
  Result<const OdEntry*, SdoAbort> StartDownload(uint16_t index,
                                                 uint8_t sub,
                                                 bool size_indicated,
                                                 uint32_t size);
  /// Writes buffer_ after checking the indicated size; answers with `ok` or an abort.
  void FinishDownload(const SdoResponse& ok);

  ObjectDictionary& od_;
  SdoServerConfig config_;
  Sink sink_;

  SdoServerState state_ = SdoServerState::kIdle;
  TimePoint last_activity_{};
  uint16_t index_ = 0;
  uint8_t sub_ = 0;
  const OdEntry* entry_ = nullptr;
  OdBytes buffer_;  // download: data received; upload: the value being sent
  bool size_indicated_ = false;
  uint32_t size_ = 0;
  bool toggle_ = false;         // toggle expected in the next segment
  size_t offset_ = 0;           // upload: bytes of buffer_ acknowledged / sent
  bool crc_ = false;            // block: both sides use the CRC
  uint8_t block_size_ = 0;      // block: segments in the current sub-block
  uint8_t seqno_ = 0;           // block download: last segment received in sequence
  bool last_received_ = false;  // block download: the segment with c = 1 arrived in sequence
  uint8_t sent_ = 0;            // block upload: segments in the sub-block just sent
};

}  // namespace tvs::protocol::canopen
