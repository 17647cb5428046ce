// The object dictionary at run time: the declarative OdEntry rows (od_types.h), assembled at
// start-up from several constexpr parts (the CiA 301 communication objects, the CiA 402 drive
// objects, the manufacturer objects) into one table sorted by (index, sub), plus one value
// store and optional per-entry hooks. The SDO server, the PDO engine and the EDS generator
// all go through this class, so access, size and range rules live in exactly one place.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <span>
#include <type_traits>
#include <vector>

#include "protocol/canopen/od_types.h"
#include "protocol/canopen/sdo_abort.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

using OdBytes = std::vector<uint8_t>;

/// Called by Read() after the access check, with `value` holding the stored bytes. It may
/// replace `value` (e.g. serve 0x6064 from the axis cache; the stored bytes stay unchanged)
/// or refuse the read: kHardware for a value that is stale because the chip did not answer,
/// kNoData / kDeviceState where that fits better. Must not call back into the dictionary's
/// SDO-level Read/Write for the same entry.
using OdReadHook = std::function<Result<void, SdoAbort>(const OdEntry& entry, OdBytes& value)>;

/// Called by Write() after the access, size and range checks passed, before the value is
/// stored. Returning an error refuses the write and leaves the stored value unchanged (e.g.
/// 0x607A → queue an LM629 move, kDeviceState when the drive is not enabled; 0x1010 with a
/// wrong signature → kDataTransfer; a PDO COB-ID change while valid → kInvalidValue).
using OdWriteHook =
    std::function<Result<void, SdoAbort>(const OdEntry& entry, std::span<const uint8_t> value)>;

/// Why a set of table parts does not form a valid dictionary (programmer errors in a table,
/// reported as a value so tests can assert them).
enum class OdBuildError : uint8_t {
  kDuplicate,            // the same (index, sub) appears twice
  kVarWithSubIndex,      // a VAR row with sub != 0
  kMissingSubZero,       // an ARRAY/RECORD without its sub-0 row
  kSubZeroNotUnsigned8,  // ARRAY/RECORD sub 0 is not UNSIGNED8
  kHighestSubMismatch,   // ARRAY/RECORD sub 0 default != highest sub-index present
  kObjectTypeMismatch,   // rows of one index disagree on the object type
  kMissingName,          // empty name, or ARRAY/RECORD sub 0 without object_name
  kLimitsInverted,       // low_limit > high_limit
  kLimitsOnNonNumeric,   // limits on a string/domain
  kDefaultOutOfRange,    // default outside the limits or outside the type's range
  kDefaultTooLong,       // default_string longer than capacity, or a string on a number
};

struct OdBuildProblem {
  OdBuildError error;
  uint16_t index = 0;
  uint8_t sub = 0;
  friend bool operator==(const OdBuildProblem&, const OdBuildProblem&) = default;
};

class ObjectDictionary {
 public:
  /// Merges `parts` (each a table; order between and inside parts does not matter, the
  /// result is sorted) and sets every value to its default for `node_id`.
  /// @returns the first problem found, with the offending (index, sub); see OdBuildError.
  static Result<ObjectDictionary, OdBuildProblem> Build(
      std::initializer_list<std::span<const OdEntry>> parts, uint8_t node_id = 0);

  /// The row for (index, sub), or nullptr. Binary search.
  const OdEntry* Find(uint16_t index, uint8_t sub) const;
  /// True if any sub-index of `index` exists.
  bool HasIndex(uint16_t index) const;
  /// The row for (index, sub).
  /// @returns kNoObject if the index does not exist, kNoSubIndex if the index exists but the
  /// sub-index does not.
  Result<const OdEntry*, SdoAbort> Lookup(uint16_t index, uint8_t sub) const;

  /// Reads a value as a CANopen client sees it (SDO upload, TPDO sampling).
  /// @returns the value's bytes (little-endian; strings without terminator, at their current
  /// length), or kNoObject / kNoSubIndex (see Lookup), kWriteOnly (access wo), or whatever the
  /// read hook returns.
  Result<OdBytes, SdoAbort> Read(uint16_t index, uint8_t sub) const;
  /// Read() into `value`, whose capacity is reused (the SDO server's transfer buffer: no
  /// allocation per upload). On error `value` holds nothing useful.
  Result<void, SdoAbort> ReadInto(uint16_t index, uint8_t sub, OdBytes& value) const;
  /// Read() of `entry` (a row of this dictionary, e.g. from Find()) into `out`: copies the
  /// first min(length, out.size()) bytes and returns the value's length. No lookup and, for a
  /// row without a read hook, no copy beyond `out` (TPDO packing).
  Result<size_t, SdoAbort> ReadTo(const OdEntry& entry, std::span<uint8_t> out) const;

  /// Writes a value as a CANopen client does (SDO download, RPDO). Checks, in this order:
  /// - kNoObject / kNoSubIndex: see Lookup;
  /// - kReadOnly: access ro or const;
  /// - kTypeMismatch (0x06070010): a fixed-size type given more or fewer bytes than its size;
  /// - kLengthTooHigh: a string/domain longer than its capacity;
  /// - kInvalidValue: BOOLEAN other than 0/1, REAL32 NaN;
  /// - kValueTooHigh / kValueTooLow: above high_limit / below low_limit;
  /// - then the write hook, whose error is returned unchanged.
  /// On success the value is stored (a string/domain takes the new length).
  Result<void, SdoAbort> Write(uint16_t index, uint8_t sub, std::span<const uint8_t> data);

  /// How many Write() calls to the application's objects (index 0x2000 and up: the
  /// manufacturer and device profile areas, not the communication area 0x1000-0x1FFF) got
  /// past the dictionary's own checks (to the write hook, which may still refuse) since
  /// Build(): the gateway runs the drive after a frame only if this moved. Local
  /// Set/SetBytes do not count.
  uint64_t application_write_count() const { return application_writes_; }

  /// Attaches hooks (replacing earlier ones). (index, sub) must exist (GW_CHECK).
  void SetReadHook(uint16_t index, uint8_t sub, OdReadHook hook);
  void SetWriteHook(uint16_t index, uint8_t sub, OdWriteHook hook);

  /// Every row in (index, sub) order (EDS generator, docs, PDO mapping checks).
  std::span<const OdEntry> entries() const { return entries_; }

  /// Sets every value whose index is in [first_index, last_index] back to its default for
  /// `node_id` (NMT reset communication: 0x1000..0x1FFF; reset application: everything).
  void RestoreDefaults(uint8_t node_id,
                       uint16_t first_index = 0x0000,
                       uint16_t last_index = 0xFFFF);

  // Local (application-side) access: no access rights, no hooks, no limits; the node and the
  // drive use it to keep their own objects current. Unknown (index, sub) or a size that does
  // not match the type is a programmer error (GW_CHECK).

  /// The stored bytes at their current length.
  std::span<const uint8_t> GetBytes(uint16_t index, uint8_t sub) const;
  /// Replaces the stored bytes; a fixed-size entry needs exactly its size, a variable-size
  /// one at most MaxSize().
  void SetBytes(uint16_t index, uint8_t sub, std::span<const uint8_t> data);

  /// The value as T (bool, [u]int8/16/32_t or float; sizeof(T) must equal the type's size).
  template <typename T>
  T Get(uint16_t index, uint8_t sub) const {
    static_assert(std::is_arithmetic_v<T> && sizeof(T) <= 4);
    const std::span<const uint8_t> b = GetBytes(index, sub);
    GW_CHECK(b.size() == sizeof(T));
    uint32_t raw = 0;
    for (size_t i = 0; i < sizeof(T); ++i)
      raw |= static_cast<uint32_t>(b[i]) << (8 * i);
    if constexpr (std::is_same_v<T, float>) {
      return std::bit_cast<float>(raw);
    } else if constexpr (std::is_same_v<T, bool>) {
      return raw != 0;
    } else {
      return static_cast<T>(raw);  // C++20: conversion to a signed type wraps
    }
  }

  template <typename T>
  void Set(uint16_t index, uint8_t sub, T value) {
    static_assert(std::is_arithmetic_v<T> && sizeof(T) <= 4);
    uint32_t raw;
    if constexpr (std::is_same_v<T, float>) {
      raw = std::bit_cast<uint32_t>(value);
    } else {
      raw = static_cast<uint32_t>(value);
    }
    uint8_t b[sizeof(T)];
    for (size_t i = 0; i < sizeof(T); ++i)
      b[i] = static_cast<uint8_t>(raw >> (8 * i));
    SetBytes(index, sub, b);
  }

 private:
  struct Slot {
    size_t offset = 0;    // into store_
    size_t capacity = 0;  // MaxSize(entry)
    size_t length = 0;    // current length (== capacity for fixed-size types)
    OdReadHook read_hook;
    OdWriteHook write_hook;
  };

  ObjectDictionary() = default;
  size_t PositionOf(uint16_t index, uint8_t sub) const;  // entries_.size() if absent
  size_t CheckedPosition(uint16_t index, uint8_t sub) const;
  void SetDefault(size_t pos, uint8_t node_id);

  std::vector<OdEntry> entries_;
  std::vector<uint32_t> keys_;  // index << 8 | sub, parallel to entries_: the binary search
                                // walks 4-byte keys, not whole rows
  std::vector<Slot> slots_;     // parallel to entries_
  std::vector<uint8_t> store_;
  mutable OdBytes hook_scratch_;  // ReadTo's value for a read hook (capacity reused)
  uint64_t application_writes_ = 0;
};

}  // namespace tvs::protocol::canopen
