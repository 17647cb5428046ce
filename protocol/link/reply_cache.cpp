#include "protocol/link/reply_cache.h"

namespace tvs {
namespace protocol {
namespace link {

const uint8_t* ReplyCache::Find(uint8_t sequence, uint16_t request_crc, size_t* size) const {
  if (!valid_ || sequence != sequence_ || request_crc != request_crc_) {
    return nullptr;
  }
  *size = size_;
  return storage_;
}

void ReplyCache::Store(uint8_t sequence, uint16_t request_crc, const uint8_t* reply, size_t size) {
  if (size > capacity_) {
    valid_ = false;
    return;
  }
  for (size_t i = 0; i < size; ++i) {
    storage_[i] = reply[i];
  }
  size_ = size;
  sequence_ = sequence;
  request_crc_ = request_crc;
  valid_ = true;
}

}  // namespace link
}  // namespace protocol
}  // namespace tvs
