// can-utils text helpers shared by the vcan tests and the benchmark tools: CANopen values as
// the little-endian hex digits cansend and candump show.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

namespace tvs::testsupport {

/// "E8030000" for 1000 with `bytes` = 4: the little-endian hex of a CANopen value.
inline std::string LeHex(uint32_t value, int bytes) {
  std::string out;
  char b[3];
  for (int i = 0; i < bytes; ++i) {
    std::snprintf(b, sizeof b, "%02X", static_cast<unsigned>((value >> (8 * i)) & 0xFF));
    out += b;
  }
  return out;
}

/// Little-endian value of the hex digits text[pos .. pos + 2*bytes).
inline uint32_t ParseLe(const std::string& text, size_t pos, int bytes) {
  uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i)
    v = (v << 8) | static_cast<uint32_t>(std::stoul(text.substr(pos + 2 * i, 2), nullptr, 16));
  return v;
}

}  // namespace tvs::testsupport
