// Object names from a CiA 306 EDS, so tvsctl accepts
// `sdo read 5 "Producer heartbeat time"` and labels PDO mappings. A small INI reader of its
// own: eds_lint.cpp's parser is not exposed, and tvsctl needs only names and data types.
// Pure: text in, table out; the built-in table comes from docs/tvs-gateway.eds, embedded at
// build time (builtin_eds.cpp.in).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "protocol/result.h"

namespace tvs::tvsctl {

/// How tvsctl shows and parses a value (`--type`).
enum class ValueType : uint8_t { kU8, kU16, kU32, kI8, kI16, kI32, kStr, kHex, kAuto };

/// "u8" ... "hex", "auto".
std::string_view Name(ValueType t);
std::optional<ValueType> ParseValueType(std::string_view text);
/// The --type matching a CiA 301 data type code (0x0001 BOOLEAN → u8, 0x0007 → u32,
/// 0x0009 VISIBLE_STRING → str, 0x000A/0x000F → hex, others → auto).
ValueType ValueTypeOf(uint16_t data_type);

struct EdsObject {
  uint16_t index = 0;
  uint8_t sub = 0;
  std::string name;        // ParameterName; subs: "<parent>.<sub name>"
  uint16_t data_type = 0;  // DataType (0 for records/arrays' parent)
  bool is_parent = false;  // [XXXX] of an ARRAY/RECORD (no value itself)
};

class EdsNames {
 public:
  /// Reads every [XXXX] / [XXXXsubY] section's ParameterName and DataType. Lines that are
  /// not sections or key=value pairs are skipped: this is a reader, eds_lint is the checker.
  static EdsNames Parse(std::string_view text);
  /// The table of tvs-gatewayd's own EDS (docs/tvs-gateway.eds at build time).
  static const EdsNames& Builtin();

  /// Looks `name` up ignoring case, blanks, '-' and '_': a VAR's name, "<record>.<sub>", or a
  /// sub-index name alone when only one object has it. Parents are never returned.
  /// @returns the object, or an error message (unknown / ambiguous name).
  Result<EdsObject, std::string> Find(std::string_view name) const;
  const EdsObject* Find(uint16_t index, uint8_t sub) const;
  const std::vector<EdsObject>& objects() const { return objects_; }

 private:
  std::vector<EdsObject> objects_;
};

/// "Producer heartbeat time" → "producerheartbeattime".
std::string NormalizeName(std::string_view name);

/// Parses `INDEX[:SUB]`, both hexadecimal with optional 0x (`1008:0`, `0x1A00:01`); sub
/// defaults to 0. Choice (docs/tvsctl.md): hex like EDS sections and candump, so `1A00:10`
/// is sub-index 16.
std::optional<std::pair<uint16_t, uint8_t>> ParseIndexSub(std::string_view text);

/// Encodes VALUE as `type` (integers accept decimal, 0x-hex, and '-' for signed; range
/// checked; hex accepts "01 02 0a" or "01020A"). kAuto is refused.
Result<std::vector<uint8_t>, std::string> EncodeValue(ValueType type, std::string_view text);
/// Formats read bytes as `type`: integers in decimal (unsigned also as 0x-hex in brackets),
/// str as text, hex as spaced bytes; kAuto: 1/2/4 bytes as unsigned, printable text as str,
/// else hex.
std::string FormatValue(ValueType type, const std::vector<uint8_t>& bytes);

}  // namespace tvs::tvsctl
