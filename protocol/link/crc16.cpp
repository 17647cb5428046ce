#include "protocol/link/crc16.h"

namespace tvs {
namespace protocol {
namespace link {

uint16_t Crc16Update(uint16_t crc, uint8_t byte) {
  // Bitwise on purpose: 8 shift/xor steps per byte is ~60 cycles on AVR, fast enough for
  // 1 Mbaud (160 cycles per byte) without a 512-byte table in the Mega's 8 KiB of RAM.
  crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(byte) << 8));
  for (uint8_t bit = 0; bit < 8; ++bit) {
    if (crc & 0x8000u) {
      crc = static_cast<uint16_t>((crc << 1) ^ kCrc16Polynomial);
    } else {
      crc = static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

uint16_t Crc16(const uint8_t* data, size_t size, uint16_t crc) {
  for (size_t i = 0; i < size; ++i) {
    crc = Crc16Update(crc, data[i]);
  }
  return crc;
}

}  // namespace link
}  // namespace protocol
}  // namespace tvs
