// Device-side duplicate detection (docs/link-protocol.md "Duplicate rule").
//
// The host retries a request whose reply it did not get, with the same sequence number and the
// same bytes. The device must answer a retry from the last reply it sent and never execute the
// request twice (an LM629 STT issued twice starts a second move). A retry is recognised by the
// sequence number AND the CRC-16 of the request content, so a restarted host that reuses a
// sequence number for a different request is not answered from a stale cache.
//
// Freestanding C++14, caller-owned storage (the firmware keeps one static buffer).
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace tvs {
namespace protocol {
namespace link {

class ReplyCache {
 public:
  /// `storage` must outlive the cache; kMaxContentSize bytes hold every reply.
  ReplyCache(uint8_t* storage, size_t capacity) : storage_(storage), capacity_(capacity) {}

  /// The cached reply content for a retry of (sequence, request_crc), or nullptr if this is a
  /// new request. *size gets the reply size on a hit.
  const uint8_t* Find(uint8_t sequence, uint16_t request_crc, size_t* size) const;

  /// Remembers `reply` (content, not the wire form) as the answer to (sequence, request_crc).
  /// A reply larger than the storage clears the cache instead (the retry is then executed
  /// again, which is safe only because the firmware never produces such a reply).
  void Store(uint8_t sequence, uint16_t request_crc, const uint8_t* reply, size_t size);

  void Clear() { valid_ = false; }
  bool valid() const { return valid_; }

 private:
  uint8_t* storage_;
  size_t capacity_;
  size_t size_ = 0;
  uint16_t request_crc_ = 0;
  uint8_t sequence_ = 0;
  bool valid_ = false;
};

}  // namespace link
}  // namespace protocol
}  // namespace tvs
