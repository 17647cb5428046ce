// CRC-16/CCITT-FALSE for the serial link (docs/link-protocol.md "Checksum").
//
// Freestanding C++14: builds with the host g++ and with avr-g++ 5.4 (no libstdc++ there, so the
// C headers <stdint.h>/<stddef.h> are used on purpose).
//
// Why CRC-16 and not pw_hdlc's CRC-32: frames are at most kMaxFrameSize (125) bytes, where a
// 16-bit CRC with polynomial 0x1021 detects every error burst of up to 16 bits and every odd
// number of bit errors (Hamming distance 4 up to 32751 bits), which is ample for a USB CDC line
// that is itself CRC-protected; and on the ATmega2560 (8-bit, no barrel shifter) the bitwise
// CRC-16 costs about half the cycles of a CRC-32 and needs no 1 KiB table.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace tvs {
namespace protocol {
namespace link {

/// CRC-16/CCITT-FALSE parameters (Greg Cook's CRC catalogue: width 16, poly 0x1021,
/// init 0xFFFF, refin/refout false, xorout 0x0000, check 0x29B1 over "123456789").
constexpr uint16_t kCrc16Init = 0xFFFF;
constexpr uint16_t kCrc16Polynomial = 0x1021;

/// Folds one byte into a running CRC. Appending the final CRC high byte first makes the CRC
/// over (data, crc_hi, crc_lo) equal 0, which the frame decoder uses to check on the fly.
uint16_t Crc16Update(uint16_t crc, uint8_t byte);

/// CRC over `size` bytes, starting from `crc` (kCrc16Init for a fresh computation).
uint16_t Crc16(const uint8_t* data, size_t size, uint16_t crc = kCrc16Init);

}  // namespace link
}  // namespace protocol
}  // namespace tvs
