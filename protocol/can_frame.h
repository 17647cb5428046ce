// The CAN frame value type, and its can-utils compact text form (`123#DEADBEEF`).
// The kernel's struct can_frame stays at the edge (gateway/socketcan_bus.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>

#include "protocol/result.h"

namespace tvs::protocol {

inline constexpr uint32_t kMaxStandardId = 0x7FF;
inline constexpr uint32_t kMaxExtendedId = 0x1FFFFFFF;
inline constexpr uint8_t kMaxCanDataLen = 8;

/// A classic CAN 2.0 data or remote frame. Invariant kept by every constructor in this
/// module: `len` <= 8 and bytes past `len` are zero, so the defaulted == compares frames.
struct CanFrame {
  uint32_t id = 0;  // 11-bit identifier, or 29-bit if `extended`
  bool extended = false;
  bool rtr = false;  // remote transmission request: `len` is the requested DLC, data all zero
  uint8_t len = 0;   // 0..8
  std::array<uint8_t, 8> data{};

  friend bool operator==(const CanFrame&, const CanFrame&) = default;
};

/// Why a text could not be parsed as a frame.
enum class CanTextError : uint8_t {
  kMissingSeparator,  // no '#'
  kBadId,             // id is not 3 or 8 hex digits
  kIdOutOfRange,      // 3-digit id above 0x7FF, or 8-digit id above 0x1FFFFFFF
  kBadHex,            // a data character that is not a hex digit (or '.' between bytes)
  kOddDigits,         // a data byte with a single hex digit
  kTooLong,           // more than 8 data bytes
  kBadRtrLength,      // `R` followed by anything but one digit 0-8
  kCanFdUnsupported,  // `##` (CAN FD) frames
};

/// A short human-readable message for `e`, for logs and CLI errors.
std::string_view Describe(CanTextError e);

/// Builds a data frame. Returns false-y (kTooLong) when more than 8 bytes are given.
Result<CanFrame, CanTextError> MakeCanFrame(uint32_t id,
                                            std::initializer_list<uint8_t> bytes,
                                            bool extended = false);

/// Formats `frame` exactly as can-utils' cansend accepts and `candump -L` prints it:
/// 3 (standard) or 8 (extended) upper-case hex digits for the id, '#', the data bytes in
/// upper-case hex; remote frames as `123#R`, with the DLC appended when it is not zero.
std::string ToString(const CanFrame& frame);

/// Parses the compact can-utils form: `123#DEADBEEF`, `123#DE.AD.BE.EF`, `123#`, `123#R`,
/// `123#R8`, `12345678#00` (8-digit ids are extended, as in cansend).
/// @returns the frame, or the first problem found (see CanTextError). Never crashes on
/// any input (fuzzed in tests/fuzz).
Result<CanFrame, CanTextError> ParseCanFrame(std::string_view text);

}  // namespace tvs::protocol
