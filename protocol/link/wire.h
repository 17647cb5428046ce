// Big-endian field helpers for link messages (docs/link-protocol.md "Byte order").
//
// Every multi-byte link field is big-endian, like the LM629 bus itself (LM629 datasheet:
// data words travel high byte first), so an LM629 word is copied to the wire unchanged
// and hex dumps read naturally. Written out byte by byte, never inherited from the host
// (docs/architecture.md: byte order is explicit). Local to protocol/link because protocol/bytes.h
// needs <cstdint>, which avr-g++ 5.4 (no libstdc++) does not have.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace tvs {
namespace protocol {
namespace link {

inline uint16_t LoadBe16(const uint8_t* p) {
  return static_cast<uint16_t>((static_cast<uint16_t>(p[0]) << 8) | p[1]);
}
inline uint32_t LoadBe32(const uint8_t* p) {
  return (static_cast<uint32_t>(p[0]) << 24) | (static_cast<uint32_t>(p[1]) << 16) |
         (static_cast<uint32_t>(p[2]) << 8) | static_cast<uint32_t>(p[3]);
}
inline void StoreBe16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v >> 8);
  p[1] = static_cast<uint8_t>(v);
}
inline void StoreBe32(uint8_t* p, uint32_t v) {
  p[0] = static_cast<uint8_t>(v >> 24);
  p[1] = static_cast<uint8_t>(v >> 16);
  p[2] = static_cast<uint8_t>(v >> 8);
  p[3] = static_cast<uint8_t>(v);
}

/// Bounded big-endian writer. After the first write that does not fit, ok() is false and
/// every later write is dropped, so callers check once at the end.
class Writer {
 public:
  Writer(uint8_t* out, size_t capacity) : out_(out), capacity_(capacity) {}

  void U8(uint8_t v) {
    if (Room(1)) {
      out_[size_++] = v;
    }
  }
  void U16(uint16_t v) {
    if (Room(2)) {
      StoreBe16(out_ + size_, v);
      size_ += 2;
    }
  }
  void U32(uint32_t v) {
    if (Room(4)) {
      StoreBe32(out_ + size_, v);
      size_ += 4;
    }
  }
  void Bytes(const uint8_t* data, size_t n) {
    if (Room(n)) {
      for (size_t i = 0; i < n; ++i) {
        out_[size_++] = data[i];
      }
    }
  }

  bool ok() const { return ok_; }
  size_t size() const { return size_; }

 private:
  bool Room(size_t n) {
    if (!ok_ || capacity_ - size_ < n) {
      ok_ = false;
      return false;
    }
    return true;
  }

  uint8_t* out_;
  size_t capacity_;
  size_t size_ = 0;
  bool ok_ = true;
};

/// Bounded big-endian reader; a read past the end returns false and leaves *v untouched.
class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  bool U8(uint8_t* v) {
    if (size_ - pos_ < 1) {
      return false;
    }
    *v = data_[pos_++];
    return true;
  }
  bool U16(uint16_t* v) {
    if (size_ - pos_ < 2) {
      return false;
    }
    *v = LoadBe16(data_ + pos_);
    pos_ += 2;
    return true;
  }
  bool U32(uint32_t* v) {
    if (size_ - pos_ < 4) {
      return false;
    }
    *v = LoadBe32(data_ + pos_);
    pos_ += 4;
    return true;
  }

  size_t remaining() const { return size_ - pos_; }
  const uint8_t* current() const { return data_ + pos_; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

}  // namespace link
}  // namespace protocol
}  // namespace tvs
