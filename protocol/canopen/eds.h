// CiA 306 Electronic Data Sheet (EDS) generator: the EDS is derived from the object-dictionary
// table (docs/architecture.md: the object dictionary has one source), never maintained by hand.
//
// The output is shaped for the two parsers that matter (docs/canopen.md, EDS choices, checked
// against python-canopen objectdictionary/eds.py and lely-core src/co/dcf.c +
// src/util/config_ini.c), and LintEds() (eds_lint.h) checks exactly those rules:
// - sections in this order: [FileInfo] [DeviceInfo] [DummyUsage] [Comments]
//   [MandatoryObjects] + its objects, [OptionalObjects] + its objects, [ManufacturerObjects]
//   + its objects; each [XXXX] before its [XXXXsubY] (python-canopen looks the parent up);
// - section names `%04X` and `%04Xsub%X` (uppercase, no leading zeros in the sub part: lely
//   builds the names it looks up with printf, python needs four index digits);
// - every VAR and sub-index carries ParameterName, ObjectType=0x7, DataType=0x%04X,
//   AccessType, DefaultValue (omitted only for an empty string/domain), PDOMapping=0|1, and
//   LowLimit/HighLimit when the table has them; ARRAY/RECORD carry ParameterName,
//   ObjectType=0x8/0x9 and SubNumber=0x%X (the number of sub-index sections);
// - numbers: UNSIGNED32 as 0x%08X (COB-IDs, identity, mapping entries are bit fields),
//   BOOLEAN/UNSIGNED8/UNSIGNED16 and signed types in decimal without leading zeros (python's
//   int(x, 0) rejects "010", lely's strtoul would read it as octal), REAL32 as the shortest
//   decimal that round-trips the float; OCTET_STRING/DOMAIN as uppercase hex digit pairs;
//   node-ID relative values in the leading form `$NODEID+0x00000600` (lely only recognises
//   $NODEID at the start of the value: with `0x600+$NODEID` it would silently read 0x600);
// - identity ([DeviceInfo] VendorNumber/ProductNumber/RevisionNumber) and NrOfRXPDO/NrOfTXPDO
//   are taken from the table (0x1018 sub 1..3 defaults; the number of 0x1400-0x15FF and
//   0x1800-0x19FF objects), so they can never disagree with the objects (the 0x1018
//   identity check of CiA 302 masters);
// - LF line endings, a final newline, no trailing blanks. UNCERTAIN: CiA 306 files written by
//   Windows tools are usually CRLF; python-canopen (universal newlines) and lely
//   (lex_break) both accept LF, and LF keeps the committed file byte-comparable in git.
//
// Regenerating the committed files (the lead's out-of-date test compares against them):
//   build/bin/tvs-gatewayd --print-eds > docs/tvs-gateway.eds
// The command builds the node's dictionary as at power-on (no stored parameters loaded),
// calls GenerateEds(info, od.entries(), DefaultOverridesFrom(od, node_id)) and prints it.
// Both generators are pure functions of their arguments: same table, same bytes.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/od_types.h"

namespace tvs::protocol::canopen {

/// Supported bit rates ([DeviceInfo] BaudRate_*). Defaults: the rates SocketCAN setups and
/// EPOS drives commonly use (125/250/500/1000 kbit/s).
struct EdsBaudRates {
  bool kbit_10 = false;
  bool kbit_20 = false;
  bool kbit_50 = false;
  bool kbit_125 = true;
  bool kbit_250 = true;
  bool kbit_500 = true;
  bool kbit_800 = false;
  bool kbit_1000 = true;
};

/// Everything in the EDS header that is not in the object dictionary. Date and time are
/// inputs, never read from a clock, so the output is deterministic.
struct EdsDeviceInfo {
  std::string_view file_name{};    // [FileInfo] FileName, e.g. "tvs-gateway.eds"
  uint8_t file_version = 1;        // FileVersion (CiA 306: UNSIGNED8)
  uint8_t file_revision = 0;       // FileRevision (UNSIGNED8)
  std::string_view description{};  // Description
  /// CiA 306 forms: CreationTime "hh:mm(AM|PM)" (e.g. "09:00AM"), CreationDate "mm-dd-yyyy".
  /// LintEds() checks the form.
  std::string_view creation_time{};
  std::string_view creation_date{};
  std::string_view created_by{};
  std::string_view vendor_name{};   // [DeviceInfo] VendorName
  std::string_view product_name{};  // ProductName
  std::string_view order_code{};    // OrderCode
  EdsBaudRates baud_rates{};
  /// [DummyUsage]: bit n (n = 1..7) set means the dummy object 0x000n may be mapped into an
  /// RPDO. This node's PDO engine accepts RPDO dummies whose size is a whole number of
  /// bytes (granularity 8), i.e. 0x0002..0x0007: 0xFC. Default: none advertised.
  uint8_t dummy_usage = 0;
  /// [Comments] Line1..LineN; the section is left out when empty.
  std::span<const std::string_view> comments{};
};

/// A default that differs from the table's default_value, e.g. the PDO mapping counts that
/// SetPdoDefaults() puts in place after Build (the table must say 8 there). For an entry with
/// default_adds_node_id, `value` is the part without the node-ID.
struct EdsDefaultOverride {
  uint16_t index = 0;
  uint8_t sub = 0;
  double value = 0;
};

/// Generates the EDS text for `table` (any order; rows are sorted by (index, sub) here).
/// Precondition (GW_CHECK): no (index, sub) appears twice, and every index in `overrides`
/// exists in `table` with a numeric type. Table rows are written as they are: a name with
/// characters the parsers cannot carry (';', '#', non-ASCII) is reported by LintEds(), not
/// rewritten here, so run LintEds() on the result in tests.
std::string GenerateEds(const EdsDeviceInfo& info,
                        std::span<const OdEntry> table,
                        std::span<const EdsDefaultOverride> overrides = {});

/// The numeric values of `od` as a master would read them now (read hooks run; where a read
/// is refused, e.g. write-only or a stale value, the stored bytes) that differ from their
/// table default_value, as overrides for GenerateEds(). Call it at power-on: after
/// Node::Create + Node::Start (which puts the PDO defaults in place), without loading stored
/// parameters and before any SDO write. Node-ID relative entries have `node_id` subtracted.
std::vector<EdsDefaultOverride> DefaultOverridesFrom(const ObjectDictionary& od, uint8_t node_id);

/// The EDS spelling of a numeric value of `type` (see the number rules above), e.g.
/// FormatEdsNumber(kUnsigned32, 0x600) == "0x00000600", FormatEdsNumber(kInteger8, -6) ==
/// "-6". Shared with the OD reference document. Precondition: IsNumeric(type).
std::string FormatEdsNumber(OdDataType type, double value);

/// The EDS DefaultValue of `entry` with numeric default `value` (`$NODEID+...` when
/// default_adds_node_id; hex digit pairs for OCTET_STRING/DOMAIN; the text of a
/// VISIBLE_STRING). Empty for an empty string/domain.
std::string FormatEdsDefault(const OdEntry& entry, double value);

/// EDS section name of an object, "%04X" (e.g. "1018"), and of a sub-index, "%04Xsub%X"
/// (e.g. "1018sub1", "1003subA").
std::string EdsObjectSection(uint16_t index);
std::string EdsSubSection(uint16_t index, uint8_t sub);

}  // namespace tvs::protocol::canopen
