// Byte-stuffed framing of the serial link (docs/link-protocol.md "Framing").
//
// Wire form of one frame:   7E | stuffed(content, crc_hi, crc_lo) | 7E
//   content = header (3 bytes) + payload (0..kMaxPayloadSize bytes), see messages.h
//   crc     = CRC-16/CCITT-FALSE over content, high byte first (crc16.h)
//   stuffing: 7E -> 7D 5E, 7D -> 7D 5D (HDLC, RFC 1662 §4.2; byte XOR 0x20 after 7D)
//
// Why HDLC-style stuffing and not COBS: the decoder must run one byte at a time from the UART
// ISR ring with no lookahead, and a flag byte that can never occur inside a frame lets it
// resynchronise on the very next flag after any corruption or a Mega reset mid-frame (the
// pw_hdlc model). COBS needs the encoder to look ahead up to 254 bytes (an
// extra buffer) and its overhead advantage (1 byte per 254) does not matter for frames this
// short. The cost is a worst case of 2x expansion, accounted for in kMaxEncodedFrameSize.
//
// Freestanding C++14 (no heap, no exceptions, no STL): shared with the AVR firmware.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace tvs {
namespace protocol {
namespace link {

constexpr uint8_t kFlag = 0x7E;       ///< Frame delimiter (HDLC flag sequence).
constexpr uint8_t kEscape = 0x7D;     ///< Control escape: the next byte is XORed with 0x20.
constexpr uint8_t kEscapeXor = 0x20;  ///< RFC 1662 §4.2.

constexpr size_t kHeaderSize = 3;  ///< version, type, sequence (messages.h).
constexpr size_t kCrcSize = 2;
/// Largest payload. Chosen so a transaction batch can carry a full LM629 initialisation (LFIL
/// with 5 words = 13 op bytes, LTRJ with 7 words = 17, a few commands) and the decoder buffer,
/// the duplicate-reply cache and the TX buffer together stay under 600 of the Mega's 8 KiB RAM.
constexpr size_t kMaxPayloadSize = 120;
/// Largest content (header + payload): what a decoded frame hands to the message layer.
constexpr size_t kMaxContentSize = kHeaderSize + kMaxPayloadSize;  // 123
/// Largest unescaped frame (content + CRC): the decoder buffer size needed to accept every
/// valid frame, and the "max frame size" reported in the hello reply.
constexpr size_t kMaxFrameSize = kMaxContentSize + kCrcSize;  // 125
/// Worst-case bytes on the wire: every content and CRC byte escaped (2 bytes each) plus the
/// opening and closing flags: 2 * 125 + 2 = 252. Fits a uint8_t length and a 256-byte ring.
constexpr size_t kMaxEncodedFrameSize = 2 * kMaxFrameSize + 2;  // 252
/// Shortest acceptable unescaped frame: a header with no payload, plus the CRC.
constexpr size_t kMinFrameSize = kHeaderSize + kCrcSize;  // 5

static_assert(kMaxEncodedFrameSize == 252, "worst-case size comment is stale");

/// Writes the wire form of `content` (flag, stuffed content + CRC, flag) into `out`.
/// @returns the number of bytes written, or 0 if `size` is 0 or above kMaxContentSize (the
///          peer's decoder would reject it) or if `capacity` is too small for this frame
///          (kMaxEncodedFrameSize always suffices). Nothing useful is left in `out` on 0.
size_t EncodeFrame(const uint8_t* content, size_t size, uint8_t* out, size_t capacity);

/// Outcome of feeding one byte to the Decoder.
enum class DecodeStatus : uint8_t {
  kNeedMore = 0,   ///< No frame ended with this byte (idle, inside a frame, or an empty frame).
  kFrame = 1,      ///< A frame with a good CRC ended: read content()/content_size() now.
  kTooLong = 2,    ///< A frame ended that did not fit the buffer (overflow, not corruption).
  kBadCrc = 3,     ///< A frame ended whose CRC did not match (corruption).
  kTooShort = 4,   ///< A frame ended with fewer than kMinFrameSize bytes (corruption).
  kBadEscape = 5,  ///< A frame ended right after an escape byte (corruption).
};

/// Byte-at-a-time HDLC-style frame decoder writing into a caller-owned buffer (after
/// pw_hdlc::Decoder). Bytes before the first flag are discarded (boot noise); every flag
/// closes the current frame and opens the next, so after any error the decoder is back in
/// sync at the next flag. Exactly one non-kNeedMore status is reported per non-empty frame.
class Decoder {
 public:
  /// `buffer` must outlive the decoder and hold at least kMaxFrameSize bytes to accept every
  /// valid frame; a smaller buffer makes larger frames report kTooLong.
  Decoder(uint8_t* buffer, size_t capacity);

  /// Feeds one received byte.
  /// @returns kFrame when a valid frame ended; kTooLong, kBadCrc, kTooShort or kBadEscape when
  ///          a broken frame ended (its bytes are dropped); kNeedMore otherwise.
  DecodeStatus Process(uint8_t byte);

  /// Content (header + payload, CRC stripped) of the last kFrame. Valid until the next
  /// Process() call; the pointer is into the caller's buffer.
  const uint8_t* content() const { return buffer_; }
  size_t content_size() const { return content_size_; }

  /// Drops any partial frame and waits for a flag again, as after construction.
  void Reset();

  /// True while a frame has begun (bytes after its opening flag) and not ended yet: a request
  /// is coming in. Noise on an idle line also opens one, so callers bound how long they wait.
  bool in_frame() const { return state_ != State::kInterFrame && size_ > 0; }

 private:
  enum class State : uint8_t { kInterFrame, kFrame, kEscape };

  DecodeStatus EndFrame(bool after_escape);
  void Append(uint8_t byte);

  uint8_t* buffer_;
  size_t capacity_;
  size_t size_ = 0;  // bytes stored (or that would have been stored) in this frame
  size_t content_size_ = 0;
  uint16_t crc_;  // running CRC over stored bytes; 0 after a good CRC (crc16.h)
  bool overflow_ = false;
  State state_ = State::kInterFrame;
};

#ifndef ARDUINO
/// Host-only: the enumerator name, e.g. "kBadCrc" (kept off the AVR, where strings cost RAM).
const char* Describe(DecodeStatus status);
#endif

}  // namespace link
}  // namespace protocol
}  // namespace tvs
