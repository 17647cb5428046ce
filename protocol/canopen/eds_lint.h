// A strict CiA 306 EDS checker: parses the INI text and reports everything that python-canopen
// (objectdictionary/eds.py: RawConfigParser + import_eds) or lely (src/co/dcf.c +
// src/util/config_ini.c, used by dcfgen / ros2_canopen) would reject, misread or silently
// drop (docs/canopen.md, EDS choices). It accepts what GenerateEds() writes (eds.h), and is
// meant for tests of generated files and for checking an EDS from elsewhere.
//
// Stricter than either tool where the two disagree, so a file that passes works with both:
// - numbers: decimal without leading zeros or 0x-hex (python's int(x, 0) rejects "010",
//   lely's strtoul reads it as octal); `-` only on signed types;
// - `$NODEID` only in the leading form `$NODEID+<number>` and only on integer types (lely's
//   co_val_lex_id recognises it only at the start; `0x180+$NODEID` makes lely read 0x180);
// - values: printable ASCII only, no ';' or '#' (lely ends a value at either, python at an
//   inline ';'), not starting with '"' (lely reads a C string literal);
// - no line that starts with blanks (RawConfigParser joins it to the previous value);
// - section names exactly as lely builds them (`%X`, `%Xsub%X`, uppercase) and as python
//   matches them (four index digits);
// - every object section listed in an object list (lely loads only listed objects), every
//   listed object present, parents before their sub-indices (python looks the parent up).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace tvs::protocol::canopen {

enum class EdsIssue : uint8_t {
  kSyntax,             // not blank/comment/[section]/key=value, a key outside a section, or a
                       // line starting with blanks (python continuation line)
  kBadCharacter,       // a key or value with characters the parsers cannot carry (see above)
  kDuplicateSection,   // python's RawConfigParser (strict) raises
  kDuplicateKey,       // python raises; lely keeps the last
  kMissingSection,     // [FileInfo], [DeviceInfo] or [MandatoryObjects] absent
  kMissingKey,         // a required key absent (ParameterName, DataType, AccessType, ...)
  kEmptyValue,         // a key that must carry a value is empty (python int("") raises)
  kBadValue,           // a value not of the form its key needs (number, 0/1, date, time, ...)
  kBadSectionName,     // an object/sub-index section not spelled `%04X` / `%04Xsub%X`
  kUnknownSection,     // a section neither tool knows
  kSubWithoutParent,   // [XXXXsubY] without [XXXX]
  kSubBeforeParent,    // [XXXXsubY] before [XXXX] (python-canopen KeyError)
  kSubOfVar,           // sub-index sections under a VAR object
  kBadObjectType,      // ObjectType not 0x7/0x8/0x9 (0x2 DOMAIN on objects), or not 0x7 on a sub
  kBadDataType,        // DataType not a CiA 301 static type code 0x0001..0x001B
  kBadAccessType,      // AccessType not ro/wo/rw/rwr/rww/const
  kBadDefaultValue,    // DefaultValue not parseable for its DataType, or out of its range
  kBadPdoMapping,      // PDOMapping not 0/1
  kBadLimit,           // LowLimit/HighLimit not parseable for the type, or on a string type
  kLimitsInverted,     // LowLimit > HighLimit
  kDefaultOutOfRange,  // DefaultValue outside [LowLimit, HighLimit]
  kSubNumberMismatch,  // SubNumber != number of [XXXXsubY] sections
  kSubNumberAndCompactSubObj,  // both given (lely error), or neither
  kMissingSubZero,             // ARRAY/RECORD without [XXXXsub0]
  kSubZeroNotUnsigned8,        // sub 0 of an ARRAY/RECORD is not UNSIGNED8 (lely warns)
  kObjectCountMismatch,        // an object list has entries beyond SupportedObjects
  kMissingListEntry,           // entry n (1..SupportedObjects) absent: lely error
  kListedWithoutSection,       // a listed object has no section
  kSectionNotListed,           // an object section in no list: lely ignores the object
  kListedTwice,                // the same index in two list entries
  kWrongList,                  // e.g. 0x2000 in [OptionalObjects], 0x1017 in [Mandatory...]
  kMissingMandatoryObject,     // 0x1000, 0x1001 or 0x1018 not listed
  kIdentityMismatch,           // [DeviceInfo] Vendor/Product/RevisionNumber != [1018subN]
  kPdoCountMismatch,           // NrOfRXPDO/NrOfTXPDO != number of 0x1400/0x1800 objects
};

/// One problem: which issue, where (section and key, empty when the problem is the whole
/// section or file), a human-readable detail, and the 1-based line (0 if not tied to one).
struct EdsProblem {
  EdsIssue issue = EdsIssue::kSyntax;
  std::string section{};
  std::string key{};
  std::string detail{};
  size_t line = 0;
};

/// Checks `text` (LF or CRLF line endings). Returns every problem found, in file order of
/// discovery; empty means both python-canopen and lely accept the file as described above.
std::vector<EdsProblem> LintEds(std::string_view text);

/// E.g. "kSubNumberMismatch".
std::string_view EdsIssueName(EdsIssue issue);

/// E.g. "line 12: [1018] SubNumber: kSubNumberMismatch: SubNumber=0x5 but 4 sub-index
/// sections".
std::string ToString(const EdsProblem& problem);

}  // namespace tvs::protocol::canopen
