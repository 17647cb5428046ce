// Object-dictionary entry types: one declarative row per (index, sub-index), the model being
// CANopenNode's OD_entry_t (301/CO_ODinterface.h) flattened to one row per sub-index
// (docs/architecture.md: the object dictionary has one source). The same rows feed the SDO server,
// the PDO engine and the EDS generator, so everything an EDS needs (CiA 306 §4) is here: names,
// object type, data type, access, PDO mapping, limits and default value.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace tvs::protocol::canopen {

/// CiA 306 object codes (EDS `ObjectType=`).
enum class OdObjectType : uint8_t {
  kVar = 0x07,
  kArray = 0x08,
  kRecord = 0x09,
};

/// CiA 301 static data types; the value is the type code (EDS `DataType=`, and the index of
/// the dummy-mapping objects 0x0001..0x0007). Only what this node uses: no 64-bit or 24-bit
/// types, so every numeric value fits a double exactly (see OdEntry).
enum class OdDataType : uint16_t {
  kBoolean = 0x0001,
  kInteger8 = 0x0002,
  kInteger16 = 0x0003,
  kInteger32 = 0x0004,
  kUnsigned8 = 0x0005,
  kUnsigned16 = 0x0006,
  kUnsigned32 = 0x0007,
  kReal32 = 0x0008,
  kVisibleString = 0x0009,
  kOctetString = 0x000A,
  kDomain = 0x000F,
};

/// Access as CiA 306 spells it (EDS `AccessType=`). kRwr: read/write, mappable to TPDOs only;
/// kRww: read/write, mappable to RPDOs only; kConst: read-only and never changes.
enum class OdAccess : uint8_t {
  kRo,
  kWo,
  kRw,
  kRwr,
  kRww,
  kConst,
};

constexpr bool IsReadable(OdAccess a) { return a != OdAccess::kWo; }
constexpr bool IsWritable(OdAccess a) {
  return a == OdAccess::kWo || a == OdAccess::kRw || a == OdAccess::kRwr || a == OdAccess::kRww;
}

/// Byte size of a value of `type` on the wire (CiA 301 §7.1.4), 0 for the variable-length
/// types (VISIBLE_STRING, OCTET_STRING, DOMAIN).
constexpr size_t FixedSize(OdDataType type) {
  switch (type) {
    case OdDataType::kBoolean:
    case OdDataType::kInteger8:
    case OdDataType::kUnsigned8:
      return 1;
    case OdDataType::kInteger16:
    case OdDataType::kUnsigned16:
      return 2;
    case OdDataType::kInteger32:
    case OdDataType::kUnsigned32:
    case OdDataType::kReal32:
      return 4;
    case OdDataType::kVisibleString:
    case OdDataType::kOctetString:
    case OdDataType::kDomain:
      return 0;
  }
  return 0;
}

constexpr bool IsVariableSize(OdDataType type) { return FixedSize(type) == 0; }
constexpr bool IsNumeric(OdDataType type) { return !IsVariableSize(type); }
constexpr bool IsSigned(OdDataType type) {
  return type == OdDataType::kInteger8 || type == OdDataType::kInteger16 ||
         type == OdDataType::kInteger32 || type == OdDataType::kReal32;
}

/// One row of the object dictionary: a VAR, or one sub-index of an ARRAY/RECORD.
/// Write tables with designated initializers; unnamed fields keep the defaults below. Every
/// member has a default initializer (even `{}`) so GCC 12's -Wmissing-field-initializers stays
/// quiet for designated initializers that name only some fields.
struct OdEntry {
  uint16_t index = 0;
  uint8_t sub = 0;
  std::string_view name{};  // EDS ParameterName of this VAR / sub-index
  /// The type of the object this row belongs to. ARRAY/RECORD: every sub-index carries it, and
  /// sub 0 is UNSIGNED8 "highest sub-index supported" with default = the highest sub present
  /// (checked by ObjectDictionary::Build).
  OdObjectType object_type = OdObjectType::kVar;
  std::string_view object_name{};  // ARRAY/RECORD: the whole object's name, on sub 0 only
  OdDataType type = OdDataType::kUnsigned32;
  OdAccess access = OdAccess::kRo;
  /// May be mapped into a PDO: TPDO if readable, RPDO if writable (kRwr/kRww narrow it).
  bool pdo_mappable = false;
  /// Numeric default and limits. A double holds every BOOLEAN/INTEGERn/UNSIGNEDn (n <= 32) and
  /// REAL32 value exactly, so one field serves all numeric types. Limits are inclusive.
  double default_value = 0;
  std::optional<double> low_limit{};
  std::optional<double> high_limit{};
  /// The default is default_value + node-ID (EDS `$NODEID+...`), e.g. 0x1200 sub 1 = 0x600+id.
  bool default_adds_node_id = false;
  /// Variable-size types: initial content and maximum length in bytes
  /// (0 = exactly default_string.size(), e.g. a const device name).
  std::string_view default_string{};
  uint16_t capacity = 0;
};

/// Strict (index, sub) order: the order of the table, of lookups and of the EDS.
constexpr bool OdKeyLess(const OdEntry& a, const OdEntry& b) {
  return a.index != b.index ? a.index < b.index : a.sub < b.sub;
}

/// True if `entries` is strictly increasing by (index, sub): sorted and without duplicates.
/// Use in a static_assert beside every constexpr table part.
constexpr bool IsSortedByIndexAndSub(std::span<const OdEntry> entries) {
  for (size_t i = 1; i < entries.size(); ++i) {
    if (!OdKeyLess(entries[i - 1], entries[i]))
      return false;
  }
  return true;
}

/// Largest value in bytes the entry can hold: the fixed size, or the capacity of a
/// variable-size entry (at least its default's length).
constexpr size_t MaxSize(const OdEntry& e) {
  if (!IsVariableSize(e.type))
    return FixedSize(e.type);
  return e.capacity > e.default_string.size() ? e.capacity : e.default_string.size();
}

/// May the entry be mapped into a TPDO (sent by this node)? Readable and mappable; kRww
/// objects are RPDO-only (CiA 306 AccessType).
constexpr bool CanMapToTpdo(const OdEntry& e) {
  return e.pdo_mappable && IsReadable(e.access) && e.access != OdAccess::kRww;
}
/// May the entry be mapped into an RPDO (written by the master)? Writable and mappable; kRwr
/// objects are TPDO-only.
constexpr bool CanMapToRpdo(const OdEntry& e) {
  return e.pdo_mappable && IsWritable(e.access) && e.access != OdAccess::kRwr;
}

/// The sub-0 row of an ARRAY/RECORD: UNSIGNED8 "Highest sub-index supported".
constexpr OdEntry OdHighestSubIndex(uint16_t index,
                                    OdObjectType object_type,
                                    std::string_view object_name,
                                    uint8_t highest_sub,
                                    OdAccess access = OdAccess::kRo) {
  return OdEntry{.index = index,
                 .sub = 0,
                 .name = "Highest sub-index supported",
                 .object_type = object_type,
                 .object_name = object_name,
                 .type = OdDataType::kUnsigned8,
                 .access = access,
                 .default_value = static_cast<double>(highest_sub)};
}

/// CiA 301 name of a data type, e.g. "UNSIGNED32" (docs, logs).
std::string_view DataTypeName(OdDataType type);
/// EDS spelling of an access type: "ro", "wo", "rw", "rwr", "rww", "const".
std::string_view EdsAccessName(OdAccess access);

/// Encodes `value` as `type` little-endian into out[0..FixedSize(type)). Integer types take
/// the value truncated towards zero and wrapped to the type's width (callers pass in-range
/// values; Build checks defaults); REAL32 rounds to the nearest float.
/// Precondition: IsNumeric(type).
void EncodeOdNumber(OdDataType type, double value, uint8_t* out);
/// Decodes FixedSize(type) little-endian bytes at `in` as `type`. Precondition: IsNumeric(type).
double DecodeOdNumber(OdDataType type, const uint8_t* in);

}  // namespace tvs::protocol::canopen
