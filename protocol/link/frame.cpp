#include "protocol/link/frame.h"

#include "protocol/link/crc16.h"

namespace tvs {
namespace protocol {
namespace link {
namespace {

bool NeedsEscape(uint8_t byte) { return byte == kFlag || byte == kEscape; }

// Appends `byte`, stuffed, to out[*pos]; false if it does not fit.
bool PutStuffed(uint8_t byte, uint8_t* out, size_t capacity, size_t* pos) {
  if (NeedsEscape(byte)) {
    if (capacity - *pos < 2) {
      return false;
    }
    out[(*pos)++] = kEscape;
    out[(*pos)++] = static_cast<uint8_t>(byte ^ kEscapeXor);
    return true;
  }
  if (capacity - *pos < 1) {
    return false;
  }
  out[(*pos)++] = byte;
  return true;
}

}  // namespace

size_t EncodeFrame(const uint8_t* content, size_t size, uint8_t* out, size_t capacity) {
  if (size == 0 || size > kMaxContentSize || capacity < 2) {
    return 0;
  }
  size_t pos = 0;
  out[pos++] = kFlag;
  uint16_t crc = kCrc16Init;
  for (size_t i = 0; i < size; ++i) {
    crc = Crc16Update(crc, content[i]);
    if (!PutStuffed(content[i], out, capacity, &pos)) {
      return 0;
    }
  }
  if (!PutStuffed(static_cast<uint8_t>(crc >> 8), out, capacity, &pos) ||
      !PutStuffed(static_cast<uint8_t>(crc & 0xFF), out, capacity, &pos) || pos >= capacity) {
    return 0;
  }
  out[pos++] = kFlag;
  return pos;
}

Decoder::Decoder(uint8_t* buffer, size_t capacity)
    : buffer_(buffer), capacity_(capacity), crc_(kCrc16Init) {}

void Decoder::Reset() {
  size_ = 0;
  content_size_ = 0;
  crc_ = kCrc16Init;
  overflow_ = false;
  state_ = State::kInterFrame;
}

void Decoder::Append(uint8_t byte) {
  if (size_ < capacity_) {
    buffer_[size_++] = byte;
    crc_ = Crc16Update(crc_, byte);
  } else {
    overflow_ = true;  // keep discarding until the flag, then report kTooLong once
  }
}

DecodeStatus Decoder::EndFrame(bool after_escape) {
  const size_t size = size_;
  const bool overflow = overflow_;
  const uint16_t crc = crc_;
  size_ = 0;
  overflow_ = false;
  crc_ = kCrc16Init;
  state_ = State::kFrame;  // this flag also opens the next frame
  content_size_ = 0;
  if (after_escape) {
    return DecodeStatus::kBadEscape;
  }
  if (overflow) {
    return DecodeStatus::kTooLong;
  }
  if (size == 0) {
    return DecodeStatus::kNeedMore;  // back-to-back flags: idle fill, not an error
  }
  if (size < kMinFrameSize) {
    return DecodeStatus::kTooShort;
  }
  if (crc != 0) {
    return DecodeStatus::kBadCrc;
  }
  content_size_ = size - kCrcSize;
  return DecodeStatus::kFrame;
}

DecodeStatus Decoder::Process(uint8_t byte) {
  switch (state_) {
    case State::kInterFrame:
      if (byte == kFlag) {
        state_ = State::kFrame;
      }
      return DecodeStatus::kNeedMore;
    case State::kFrame:
      if (byte == kFlag) {
        return EndFrame(false);
      }
      if (byte == kEscape) {
        state_ = State::kEscape;
      } else {
        Append(byte);
      }
      return DecodeStatus::kNeedMore;
    case State::kEscape:
      if (byte == kFlag) {
        return EndFrame(true);
      }
      state_ = State::kFrame;
      Append(static_cast<uint8_t>(byte ^ kEscapeXor));
      return DecodeStatus::kNeedMore;
  }
  return DecodeStatus::kNeedMore;
}

#ifndef ARDUINO
const char* Describe(DecodeStatus status) {
  switch (status) {
    case DecodeStatus::kNeedMore:
      return "kNeedMore";
    case DecodeStatus::kFrame:
      return "kFrame";
    case DecodeStatus::kTooLong:
      return "kTooLong";
    case DecodeStatus::kBadCrc:
      return "kBadCrc";
    case DecodeStatus::kTooShort:
      return "kTooShort";
    case DecodeStatus::kBadEscape:
      return "kBadEscape";
  }
  return "?";
}
#endif

}  // namespace link
}  // namespace protocol
}  // namespace tvs
