// Test helpers for protocol/link tests (host only): hex text <-> bytes, framing a content.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "protocol/link/frame.h"

namespace tvs::protocol::link::testing {

/// "7E 01 0A" (spaces optional) -> bytes. Test inputs are literals, so a bad digit is a test bug.
inline std::vector<uint8_t> FromHex(const std::string& text) {
  std::vector<uint8_t> out;
  int nibble = -1;
  for (char c : text) {
    int v = -1;
    if (c >= '0' && c <= '9')
      v = c - '0';
    if (c >= 'A' && c <= 'F')
      v = c - 'A' + 10;
    if (c >= 'a' && c <= 'f')
      v = c - 'a' + 10;
    if (v < 0)
      continue;
    if (nibble < 0) {
      nibble = v;
    } else {
      out.push_back(static_cast<uint8_t>(nibble << 4 | v));
      nibble = -1;
    }
  }
  return out;
}

/// Bytes -> "7E 01 0A" (upper case, single spaces), the form the docs use.
inline std::string ToHex(const uint8_t* data, size_t size) {
  std::string out;
  char buf[4];
  for (size_t i = 0; i < size; ++i) {
    std::snprintf(buf, sizeof buf, "%02X", data[i]);
    if (i != 0)
      out += ' ';
    out += buf;
  }
  return out;
}
inline std::string ToHex(const std::vector<uint8_t>& v) { return ToHex(v.data(), v.size()); }

/// Wire form of a content, or an empty vector if EncodeFrame refused it.
inline std::vector<uint8_t> Framed(const uint8_t* content, size_t size) {
  std::vector<uint8_t> out(kMaxEncodedFrameSize);
  out.resize(EncodeFrame(content, size, out.data(), out.size()));
  return out;
}

}  // namespace tvs::protocol::link::testing
