// CiA 301 store / restore parameters (0x1010 / 0x1011, CiA 301 §7.5.2.13-14; EPOS behaviour):
// the signatures, and the byte blob the gateway keeps on disk. The core only serialises and
// parses; the atomic file write (tmp + fsync + rename) is gateway/ work.
//
// Blob layout (all little-endian; docs/canopen.md "Node"):
//   offset 0  magic   4 bytes  'T' 'V' 'S' 'P'
//          4  version u16      kStoreFormatVersion
//          6  count   u16      number of records
//          8  length  u32      bytes of records that follow
//         12  records          each: index u16, sub u8, size u8, `size` value bytes
//   12+length crc     u32      CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320, init and
//                              final xor 0xFFFFFFFF) over bytes [0, 12+length)
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "protocol/result.h"

namespace tvs::protocol::canopen {

/// 0x1010 write value "save" (bytes 's' 'a' 'v' 'e' little-endian).
inline constexpr uint32_t kStoreSignature = 0x65766173;
/// 0x1011 write value "load" (bytes 'l' 'o' 'a' 'd' little-endian).
inline constexpr uint32_t kRestoreSignature = 0x64616F6C;
/// Reading 0x1010 sub n: bit 0 = the device stores on command; bit 1 (autonomous) = 0.
inline constexpr uint32_t kStoreOnCommand = 0x00000001;
/// Reading 0x1011 sub n: bit 0 = the device restores defaults on command.
inline constexpr uint32_t kRestoreOnCommand = 0x00000001;

inline constexpr uint32_t kStoreMagic = 0x50535654;  // "TVSP" read as LE32
inline constexpr uint16_t kStoreFormatVersion = 1;
inline constexpr size_t kStoreHeaderSize = 12;
inline constexpr size_t kStoreCrcSize = 4;

/// One stored object value.
struct StoredRecord {
  uint16_t index = 0;
  uint8_t sub = 0;
  std::vector<uint8_t> value;  // at most 255 bytes
  friend bool operator==(const StoredRecord&, const StoredRecord&) = default;
};

/// Why a blob is refused. Every error means "use the defaults", but the gateway logs which.
enum class StoreError : uint8_t {
  kTooShort,            // shorter than header + CRC
  kBadMagic,            // not our file (foreign data)
  kUnsupportedVersion,  // written by another format version
  kBadLength,           // header length does not match the blob size (truncated / padded)
  kBadCrc,              // content corrupted
  kBadRecord,           // a record runs past the end, or the count does not match
};

std::string_view Describe(StoreError e);

/// CRC-32 as used in the blob (check value of "123456789" = 0xCBF43926).
uint32_t StoreCrc32(std::span<const uint8_t> bytes);

/// Serialises `records` (each value at most 255 bytes: GW_CHECK; at most 65535 records).
std::vector<uint8_t> SerializeStoredParameters(std::span<const StoredRecord> records);

/// Parses a blob written by SerializeStoredParameters. Errors: see StoreError, checked in the
/// order kTooShort, kBadMagic, kUnsupportedVersion, kBadLength, kBadCrc, kBadRecord.
Result<std::vector<StoredRecord>, StoreError> ParseStoredParameters(std::span<const uint8_t> blob);

}  // namespace tvs::protocol::canopen
