// SDO messages (CiA 301 v4.2 §7.2.4.3; docs/canopen.md "SDO codec") as plain structs, and pure
// encode/decode functions for both sides: the server (sdo_server.h) decodes requests and
// encodes responses; a client (tvsctl, tests) does the reverse. No state, no I/O; every
// function is checked against literal can-utils frames in sdo_codec_test.cpp.
//
// Frame layout: 8 bytes; byte 0 = command specifier, bytes 1-2 = index (LE), byte 3 =
// sub-index, bytes 4-7 = data / size / abort code (LE). Encoders always produce DLC 8 with
// unused bytes zero (CiA 301: "reserved"). Decoders read the 8 data bytes and do not check the
// DLC (bytes past `len` are zero by the CanFrame invariant); the server decides what to do
// with frames whose DLC is not 8.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <variant>

#include "protocol/can_frame.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// Default SDO COB-IDs of the pre-defined connection set (CiA 301 §7.3.5; 0x1200 sub 1/2).
constexpr uint32_t SdoRequestCobId(uint8_t node_id) { return 0x600u + node_id; }  // client → server
constexpr uint32_t SdoResponseCobId(uint8_t node_id) {
  return 0x580u + node_id;
}  // server → client

inline constexpr size_t kSdoExpeditedMax = 4;     // bytes in an expedited transfer
inline constexpr size_t kSdoSegmentData = 7;      // bytes per (block) segment
inline constexpr uint8_t kSdoMaxBlockSize = 127;  // segments per sub-block (blksize 1..127)

// ---- Both directions -------------------------------------------------------------------

/// Abort SDO transfer (cs 0x80), sent by either side.
struct SdoAbortTransfer {
  uint16_t index = 0;
  uint8_t sub = 0;
  SdoAbort code = SdoAbort::kGeneral;  // may hold any 32-bit value a peer sends
  friend bool operator==(const SdoAbortTransfer&, const SdoAbortTransfer&) = default;
};

/// Block acknowledgement (cs 0xA2): the server's after a download sub-block, the client's
/// after an upload sub-block. `ackseq` = last segment received in sequence (0 = none),
/// `block_size` = segments in the next sub-block.
struct SdoBlockAck {
  uint8_t ackseq = 0;
  uint8_t block_size = 0;
  friend bool operator==(const SdoBlockAck&, const SdoBlockAck&) = default;
};

/// A segment inside a sub-block (either direction): byte 0 = c<<7 | seqno, then 7 data bytes
/// (the last segment's unused byte count travels in the end message). It has no command
/// specifier, so it is decoded only when the state machine expects one.
struct SdoBlockSegment {
  uint8_t seqno = 0;  // 1..127
  bool last = false;  // c: no more segments in this transfer
  std::array<uint8_t, 7> data{};
  friend bool operator==(const SdoBlockSegment&, const SdoBlockSegment&) = default;
};

// ---- Client → server requests ----------------------------------------------------------

/// Initiate download (ccs 1). Expedited: `data[0..size)` holds the value; without
/// size_indicated (0x22) size is 4 and the server takes the length from the object.
/// Segmented (!expedited): `size` is the total length when size_indicated (0x21), else 0 (0x20).
struct SdoDownloadInitiateReq {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool expedited = false;
  bool size_indicated = false;
  uint32_t size = 0;
  std::array<uint8_t, 4> data{};
  friend bool operator==(const SdoDownloadInitiateReq&, const SdoDownloadInitiateReq&) = default;
};

/// Download segment (ccs 0): `data[0..len)` with len = 7 - n.
struct SdoDownloadSegmentReq {
  bool toggle = false;
  bool last = false;
  uint8_t len = 0;
  std::array<uint8_t, 7> data{};
  friend bool operator==(const SdoDownloadSegmentReq&, const SdoDownloadSegmentReq&) = default;
};

/// Initiate upload (ccs 2, 0x40).
struct SdoUploadInitiateReq {
  uint16_t index = 0;
  uint8_t sub = 0;
  friend bool operator==(const SdoUploadInitiateReq&, const SdoUploadInitiateReq&) = default;
};

/// Upload segment request (ccs 3, 0x60 / 0x70).
struct SdoUploadSegmentReq {
  bool toggle = false;
  friend bool operator==(const SdoUploadSegmentReq&, const SdoUploadSegmentReq&) = default;
};

/// Initiate block download (ccs 6, cs 0: 0xC0 | cc<<2 | s<<1).
struct SdoBlockDownloadInitiateReq {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool crc_supported = false;
  bool size_indicated = false;
  uint32_t size = 0;
  friend bool operator==(const SdoBlockDownloadInitiateReq&,
                         const SdoBlockDownloadInitiateReq&) = default;
};

/// End block download (ccs 6, cs 1: 0xC1 | n<<2): `unused` = bytes of the last segment
/// without data (n, 0..7; 7 only for an empty transfer); `crc` = CRC of all data (SdoBlockCrc) if
/// both sides support it.
struct SdoBlockDownloadEndReq {
  uint8_t unused = 0;
  uint16_t crc = 0;
  friend bool operator==(const SdoBlockDownloadEndReq&, const SdoBlockDownloadEndReq&) = default;
};

/// Initiate block upload (ccs 5, cs 0: 0xA0 | cc<<2). `protocol_switch_threshold` (pst): if
/// not 0 and the data is at most this many bytes, the server may answer with a plain
/// (expedited/segmented) upload instead.
struct SdoBlockUploadInitiateReq {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool crc_supported = false;
  uint8_t block_size = 0;
  uint8_t protocol_switch_threshold = 0;
  friend bool operator==(const SdoBlockUploadInitiateReq&,
                         const SdoBlockUploadInitiateReq&) = default;
};

/// Start block upload (0xA3), after the server's initiate response.
struct SdoBlockUploadStartReq {
  friend bool operator==(const SdoBlockUploadStartReq&, const SdoBlockUploadStartReq&) = default;
};

/// The client's answer to the server's end block upload (0xA1).
struct SdoBlockUploadEndResp {
  friend bool operator==(const SdoBlockUploadEndResp&, const SdoBlockUploadEndResp&) = default;
};

using SdoRequest = std::variant<SdoDownloadInitiateReq,
                                SdoDownloadSegmentReq,
                                SdoUploadInitiateReq,
                                SdoUploadSegmentReq,
                                SdoAbortTransfer,
                                SdoBlockDownloadInitiateReq,
                                SdoBlockDownloadEndReq,
                                SdoBlockUploadInitiateReq,
                                SdoBlockUploadStartReq,
                                SdoBlockAck,
                                SdoBlockUploadEndResp>;

// ---- Server → client responses ---------------------------------------------------------

/// Initiate download response (scs 3, 0x60).
struct SdoDownloadInitiateResp {
  uint16_t index = 0;
  uint8_t sub = 0;
  friend bool operator==(const SdoDownloadInitiateResp&, const SdoDownloadInitiateResp&) = default;
};

/// Download segment response (scs 1, 0x20 | t<<4), echoing the client's toggle.
struct SdoDownloadSegmentResp {
  bool toggle = false;
  friend bool operator==(const SdoDownloadSegmentResp&, const SdoDownloadSegmentResp&) = default;
};

/// Initiate upload response (scs 2). Expedited: data[0..size) (0x4F/0x4B/0x47/0x43 for
/// 1..4 bytes). Segmented: size of the whole value when size_indicated (0x41).
struct SdoUploadInitiateResp {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool expedited = false;
  bool size_indicated = false;
  uint32_t size = 0;
  std::array<uint8_t, 4> data{};
  friend bool operator==(const SdoUploadInitiateResp&, const SdoUploadInitiateResp&) = default;
};

/// Upload segment response (scs 0): data[0..len), len = 7 - n.
struct SdoUploadSegmentResp {
  bool toggle = false;
  bool last = false;
  uint8_t len = 0;
  std::array<uint8_t, 7> data{};
  friend bool operator==(const SdoUploadSegmentResp&, const SdoUploadSegmentResp&) = default;
};

/// Initiate block download response (scs 5, cs 0: 0xA0 | sc<<2).
struct SdoBlockDownloadInitiateResp {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool crc_supported = false;
  uint8_t block_size = 0;
  friend bool operator==(const SdoBlockDownloadInitiateResp&,
                         const SdoBlockDownloadInitiateResp&) = default;
};

/// End block download response (0xA1).
struct SdoBlockDownloadEndResp {
  friend bool operator==(const SdoBlockDownloadEndResp&, const SdoBlockDownloadEndResp&) = default;
};

/// Initiate block upload response (scs 6, cs 0: 0xC0 | sc<<2 | s<<1).
struct SdoBlockUploadInitiateResp {
  uint16_t index = 0;
  uint8_t sub = 0;
  bool crc_supported = false;
  bool size_indicated = false;
  uint32_t size = 0;
  friend bool operator==(const SdoBlockUploadInitiateResp&,
                         const SdoBlockUploadInitiateResp&) = default;
};

/// End block upload (scs 6, cs 1: 0xC1 | n<<2), sent by the server after the last ack.
struct SdoBlockUploadEndReq {
  uint8_t unused = 0;
  uint16_t crc = 0;
  friend bool operator==(const SdoBlockUploadEndReq&, const SdoBlockUploadEndReq&) = default;
};

using SdoResponse = std::variant<SdoDownloadInitiateResp,
                                 SdoDownloadSegmentResp,
                                 SdoUploadInitiateResp,
                                 SdoUploadSegmentResp,
                                 SdoAbortTransfer,
                                 SdoBlockDownloadInitiateResp,
                                 SdoBlockAck,
                                 SdoBlockDownloadEndResp,
                                 SdoBlockUploadInitiateResp,
                                 SdoBlockUploadEndReq>;

// ---- Encode / decode --------------------------------------------------------------------

/// Encodes a client request as an 8-byte frame on `cob_id` (normally SdoRequestCobId(node)).
/// Precondition (GW_CHECK): expedited sizes 1..4, segment len 0..7, block `unused` 0..7.
CanFrame EncodeSdoRequest(uint32_t cob_id, const SdoRequest& request);
/// Encodes a server response as an 8-byte frame on `cob_id` (normally SdoResponseCobId(node)).
CanFrame EncodeSdoResponse(uint32_t cob_id, const SdoResponse& response);
/// Encodes a sub-block segment (client's in a block download, server's in a block upload).
CanFrame EncodeSdoBlockSegment(uint32_t cob_id, const SdoBlockSegment& segment);

/// Decodes a frame a client sent to a server.
/// @returns kUnknownCommand for a command specifier CiA 301 does not define for a client
/// (ccs 7, or ccs 5/6 with an undefined cs).
Result<SdoRequest, SdoAbort> DecodeSdoRequest(const CanFrame& frame);
/// Decodes a frame a server sent to a client. An abort is a value (SdoAbortTransfer), not an
/// error. @returns kUnknownCommand for an undefined scs (7, or 5/6 with an undefined cs).
Result<SdoResponse, SdoAbort> DecodeSdoResponse(const CanFrame& frame);
/// Decodes a sub-block segment. Never fails; the receiver checks seqno.
SdoBlockSegment DecodeSdoBlockSegment(const CanFrame& frame);

/// CRC of block transfers (CiA 301 §7.2.4.3.16): CRC-16-CCITT, polynomial 0x1021
/// (x^16 + x^12 + x^5 + 1), initial value 0, no reflection, no final XOR (the "XMODEM"
/// variant; check value 0x31C3 for "123456789"). Pass the previous result as `crc` to
/// continue over several chunks.
uint16_t SdoBlockCrc(std::span<const uint8_t> data, uint16_t crc = 0);

// ---- Client-side conveniences -----------------------------------------------------------

/// Expedited download of 1..4 bytes with size indicated (0x2F/0x2B/0x27/0x23).
SdoDownloadInitiateReq MakeExpeditedDownload(uint16_t index,
                                             uint8_t sub,
                                             std::span<const uint8_t> data);
/// Expedited upload response of 1..4 bytes (0x4F/0x4B/0x47/0x43).
SdoUploadInitiateResp MakeExpeditedUploadResp(uint16_t index,
                                              uint8_t sub,
                                              std::span<const uint8_t> data);

}  // namespace tvs::protocol::canopen
