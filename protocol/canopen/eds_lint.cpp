#include "protocol/canopen/eds_lint.h"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <map>
#include <optional>
#include <set>

namespace tvs::protocol::canopen {
namespace {

// ---------------------------------------------------------------------------------------------
// INI layer

struct IniKey {
  std::string name;
  std::string value;
  size_t line = 0;
};

struct IniSection {
  std::string name;
  size_t line = 0;
  std::vector<IniKey> keys;

  const IniKey* Find(std::string_view key) const {
    for (const IniKey& k : keys) {
      if (k.name == key)
        return &k;
    }
    return nullptr;
  }
};

bool IsBlank(char c) { return c == ' ' || c == '\t'; }
bool IsGraph(char c) { return c > 0x20 && c < 0x7F; }
bool IsPrint(char c) { return c >= 0x20 && c < 0x7F; }

std::string_view TrimRight(std::string_view s) {
  while (!s.empty() && (IsBlank(s.back()) || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}
std::string_view TrimLeft(std::string_view s) {
  while (!s.empty() && IsBlank(s.front()))
    s.remove_prefix(1);
  return s;
}

class Linter {
 public:
  explicit Linter(std::string_view text) { Parse(text); }

  std::vector<EdsProblem> Run() {
    CheckFileInfo();
    CheckDeviceInfo();
    CheckDummyUsage();
    CheckComments();
    CheckObjectLists();
    CheckSections();
    return std::move(problems_);
  }

 private:
  void Report(EdsIssue issue,
              std::string_view section,
              std::string_view key,
              std::string detail,
              size_t line) {
    problems_.push_back(EdsProblem{.issue = issue,
                                   .section = std::string(section),
                                   .key = std::string(key),
                                   .detail = std::move(detail),
                                   .line = line});
  }
  void Report(EdsIssue issue, const IniSection& s, const IniKey& k, std::string detail) {
    Report(issue, s.name, k.name, std::move(detail), k.line);
  }

  void Parse(std::string_view text);
  const IniSection* Section(std::string_view name) const {
    const auto it = by_name_.find(std::string(name));
    return it == by_name_.end() ? nullptr : &sections_[it->second];
  }

  // Returns the key if present and non-empty; reports kMissingKey / kEmptyValue otherwise.
  const IniKey* Require(const IniSection& s, std::string_view key) {
    const IniKey* k = s.Find(key);
    if (k == nullptr) {
      Report(EdsIssue::kMissingKey, s.name, key, "required key missing", s.line);
      return nullptr;
    }
    if (k->value.empty()) {
      Report(EdsIssue::kEmptyValue, s, *k, "empty value");
      return nullptr;
    }
    return k;
  }
  std::optional<uint64_t> RequireNumber(const IniSection& s,
                                        std::string_view key,
                                        uint64_t max,
                                        bool required = true);

  void CheckFileInfo();
  void CheckDeviceInfo();
  void CheckDummyUsage();
  void CheckComments();
  void CheckObjectLists();
  void CheckSections();
  void CheckObject(const IniSection& s, uint16_t index);
  // Checks the VAR keys of an object or sub-index section; returns the DataType if valid.
  std::optional<uint16_t> CheckVarKeys(const IniSection& s);

  std::vector<IniSection> sections_;
  std::map<std::string, size_t> by_name_;  // first occurrence of each section name
  std::vector<EdsProblem> problems_;
  std::map<uint16_t, std::string> listed_;  // index -> list section it is in
};

void Linter::Parse(std::string_view text) {
  size_t line_no = 0;
  IniSection* current = nullptr;
  std::set<std::string> seen_sections;
  while (!text.empty()) {
    const size_t nl = text.find('\n');
    std::string_view raw = text.substr(0, nl);
    text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
    ++line_no;
    const std::string_view line = TrimRight(raw);
    // Both arms string_view: `current->name : ""` would build a temporary std::string and
    // leave the view dangling (found by ASan).
    const std::string_view section_name =
        current != nullptr ? std::string_view(current->name) : std::string_view();
    if (line.empty())
      continue;
    if (IsBlank(line.front())) {
      Report(EdsIssue::kSyntax,
             section_name,
             "",
             "line starts with blanks (python's RawConfigParser joins it to the previous value)",
             line_no);
      continue;
    }
    if (line.front() == ';' || line.front() == '#')
      continue;
    if (line.front() == '[') {
      if (line.back() != ']' || line.size() < 3) {
        Report(EdsIssue::kSyntax, section_name, "", "malformed section header", line_no);
        continue;
      }
      const std::string name(line.substr(1, line.size() - 2));
      if (!std::all_of(name.begin(), name.end(), [](char c) {
            return IsGraph(c) && c != '#' && c != ';' && c != '[' && c != ']';
          })) {
        Report(EdsIssue::kBadCharacter, name, "", "section name characters", line_no);
      }
      sections_.push_back(IniSection{.name = name, .line = line_no, .keys = {}});
      if (!seen_sections.insert(name).second) {
        Report(EdsIssue::kDuplicateSection, name, "", "section appears twice", line_no);
      } else {
        by_name_[name] = sections_.size() - 1;
      }
      current = &sections_.back();
      continue;
    }
    const size_t eq = line.find('=');
    if (eq == std::string_view::npos) {
      Report(EdsIssue::kSyntax, section_name, "", "expected key=value", line_no);
      continue;
    }
    const std::string key(TrimRight(line.substr(0, eq)));
    const std::string value(TrimLeft(line.substr(eq + 1)));
    if (current == nullptr) {
      Report(EdsIssue::kSyntax, "", key, "key before the first section", line_no);
      continue;
    }
    if (key.empty() || !std::all_of(key.begin(), key.end(), [](char c) {
          return IsGraph(c) && c != '#' && c != ';' && c != '=' && c != ':';
        })) {
      Report(EdsIssue::kBadCharacter, current->name, key, "key characters", line_no);
    }
    if (!std::all_of(value.begin(), value.end(), [](char c) {
          return IsPrint(c) && c != '#' && c != ';';
        })) {
      Report(EdsIssue::kBadCharacter,
             current->name,
             key,
             "value must be printable ASCII without ';' or '#' (lely ends the value there)",
             line_no);
    } else if (!value.empty() && value.front() == '"') {
      Report(EdsIssue::kBadCharacter,
             current->name,
             key,
             "value starts with '\"' (lely reads a C string, python keeps the quotes)",
             line_no);
    }
    if (current->Find(key) != nullptr) {
      Report(EdsIssue::kDuplicateKey, current->name, key, "key appears twice", line_no);
      continue;
    }
    current->keys.push_back(IniKey{.name = key, .value = value, .line = line_no});
  }
}

// ---------------------------------------------------------------------------------------------
// Values

// A parsed integer: sign and magnitude, so every UNSIGNED64 and INTEGER64 value fits.
struct Integer {
  bool negative = false;
  uint64_t magnitude = 0;
};

// Decimal without leading zeros, or 0x/0X hex; '-' only if `allow_sign`.
std::optional<Integer> ParseInteger(std::string_view s, bool allow_sign) {
  Integer out;
  if (allow_sign && !s.empty() && s.front() == '-') {
    out.negative = true;
    s.remove_prefix(1);
  }
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    base = 16;
    s.remove_prefix(2);
  } else if (s.size() > 1 && s[0] == '0') {
    return std::nullopt;  // "010": octal for lely, an error for python
  }
  if (s.empty())
    return std::nullopt;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out.magnitude, base);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size())
    return std::nullopt;
  if (out.negative && out.magnitude == 0)
    out.negative = false;
  return out;
}

// -1, 0, 1.
int Compare(const Integer& a, const Integer& b) {
  if (a.negative != b.negative)
    return a.negative ? -1 : 1;
  if (a.magnitude == b.magnitude)
    return 0;
  const bool less = a.magnitude < b.magnitude;
  return (less != a.negative) ? -1 : 1;
}

std::optional<double> ParseReal(std::string_view s) {
  // -?digits(.digits)?([eE][+-]?digits)?: what python's float() and C's strtod both read.
  size_t i = 0;
  auto digits = [&] {
    const size_t start = i;
    while (i < s.size() && s[i] >= '0' && s[i] <= '9')
      ++i;
    return i > start;
  };
  if (i < s.size() && s[i] == '-')
    ++i;
  if (!digits())
    return std::nullopt;
  if (i < s.size() && s[i] == '.') {
    ++i;
    if (!digits())
      return std::nullopt;
  }
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-'))
      ++i;
    if (!digits())
      return std::nullopt;
  }
  if (i != s.size())
    return std::nullopt;
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc())
    return std::nullopt;
  return v;
}

enum class Kind : uint8_t { kInteger, kReal, kVisible, kHexBytes };

struct TypeInfo {
  Kind kind = Kind::kInteger;
  bool is_signed = false;
  int bits = 0;  // integers: width; BOOLEAN: 1
};

// CiA 301 static data types 0x0001..0x001B (0x000E and 0x0017 are reserved).
std::optional<TypeInfo> LookupType(uint64_t code) {
  switch (code) {
    case 0x01:
      return TypeInfo{Kind::kInteger, false, 1};
    case 0x02:
      return TypeInfo{Kind::kInteger, true, 8};
    case 0x03:
      return TypeInfo{Kind::kInteger, true, 16};
    case 0x04:
      return TypeInfo{Kind::kInteger, true, 32};
    case 0x05:
      return TypeInfo{Kind::kInteger, false, 8};
    case 0x06:
      return TypeInfo{Kind::kInteger, false, 16};
    case 0x07:
      return TypeInfo{Kind::kInteger, false, 32};
    case 0x08:
    case 0x11:
      return TypeInfo{Kind::kReal, true, 0};
    case 0x09:
    case 0x0B:
      return TypeInfo{Kind::kVisible, false, 0};
    case 0x0A:
    case 0x0F:
      return TypeInfo{Kind::kHexBytes, false, 0};
    case 0x0C:
    case 0x0D:
      return TypeInfo{Kind::kInteger, false, 48};  // TIME_OF_DAY / TIME_DIFFERENCE
    case 0x10:
      return TypeInfo{Kind::kInteger, true, 24};
    case 0x12:
      return TypeInfo{Kind::kInteger, true, 40};
    case 0x13:
      return TypeInfo{Kind::kInteger, true, 48};
    case 0x14:
      return TypeInfo{Kind::kInteger, true, 56};
    case 0x15:
      return TypeInfo{Kind::kInteger, true, 64};
    case 0x16:
      return TypeInfo{Kind::kInteger, false, 24};
    case 0x18:
      return TypeInfo{Kind::kInteger, false, 40};
    case 0x19:
      return TypeInfo{Kind::kInteger, false, 48};
    case 0x1A:
      return TypeInfo{Kind::kInteger, false, 56};
    case 0x1B:
      return TypeInfo{Kind::kInteger, false, 64};
    default:
      return std::nullopt;
  }
}

bool InRange(const TypeInfo& t, const Integer& v) {
  if (!t.is_signed) {
    if (v.negative)
      return false;
    return t.bits >= 64 || v.magnitude <= ((uint64_t{1} << t.bits) - 1);
  }
  const uint64_t limit = uint64_t{1} << (t.bits - 1);
  return v.negative ? v.magnitude <= limit : v.magnitude < limit;
}

// A parsed numeric value (integer or real) for limit comparisons.
struct Value {
  std::optional<Integer> integer;
  double real = 0;
};

// Parses a number of type `t`; `error` says why not.
std::optional<Value> ParseNumber(const TypeInfo& t, std::string_view s, std::string& error) {
  if (t.kind == Kind::kReal) {
    const std::optional<double> r = ParseReal(s);
    if (!r) {
      error = "not a decimal real number";
      return std::nullopt;
    }
    return Value{.integer = std::nullopt, .real = *r};
  }
  const std::optional<Integer> i = ParseInteger(s, t.is_signed);
  if (!i) {
    error = t.is_signed ? "not a decimal or 0x number" : "not an unsigned decimal or 0x number";
    return std::nullopt;
  }
  if (!InRange(t, *i)) {
    error = "out of the data type's range";
    return std::nullopt;
  }
  return Value{.integer = i, .real = 0};
}

int CompareValues(const Value& a, const Value& b) {
  if (a.integer && b.integer)
    return Compare(*a.integer, *b.integer);
  return a.real < b.real ? -1 : (a.real > b.real ? 1 : 0);
}

constexpr std::string_view kNodeId = "$NODEID";

bool IsHex(char c) {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

bool IsUpperHex(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'F');
  });
}

std::string Hex4(uint16_t v) {
  static constexpr char kDigits[] = "0123456789ABCDEF";
  std::string out(4, '0');
  for (int i = 3; i >= 0; --i) {
    out[static_cast<size_t>(i)] = kDigits[v & 0xF];
    v = static_cast<uint16_t>(v >> 4);
  }
  return out;
}

std::string Str(uint64_t v) { return std::to_string(v); }

// Four hex digits -> index (caller checked the digits).
uint16_t ParseHex16(std::string_view s) {
  uint16_t v = 0;
  (void)std::from_chars(s.data(), s.data() + s.size(), v, 16);
  return v;
}

// The part after "sub" as lely spells it: uppercase hex, no leading zeros, 0..FE.
bool IsCanonicalSub(std::string_view sub) {
  return IsUpperHex(sub) && (sub.size() == 1 || sub.front() != '0') && sub.size() <= 2 &&
         sub != "FF";
}

// ---------------------------------------------------------------------------------------------
// Checks

std::optional<uint64_t> Linter::RequireNumber(const IniSection& s,
                                              std::string_view key,
                                              uint64_t max,
                                              bool required) {
  const IniKey* k = required ? Require(s, key) : s.Find(key);
  if (k == nullptr)
    return std::nullopt;
  if (!required && k->value.empty()) {
    Report(EdsIssue::kEmptyValue, s, *k, "empty value (python int(x, 0) raises)");
    return std::nullopt;
  }
  const std::optional<Integer> v = ParseInteger(k->value, false);
  if (!v || v->magnitude > max) {
    Report(EdsIssue::kBadValue,
           s,
           *k,
           "expected a number 0.." + Str(max) + ", got '" + k->value + "'");
    return std::nullopt;
  }
  return v->magnitude;
}

void Linter::CheckFileInfo() {
  const IniSection* s = Section("FileInfo");
  if (s == nullptr) {
    Report(EdsIssue::kMissingSection, "FileInfo", "", "required section missing", 0);
    return;
  }
  for (std::string_view key : {"FileName", "Description", "CreatedBy"})
    Require(*s, key);
  RequireNumber(*s, "FileVersion", 255);
  RequireNumber(*s, "FileRevision", 255);
  if (const IniKey* k = Require(*s, "EDSVersion"); k != nullptr && k->value != "4.0")
    Report(EdsIssue::kBadValue, *s, *k, "expected 4.0");
  // CiA 306: CreationTime hh:mm(AM|PM), CreationDate mm-dd-yyyy.
  if (const IniKey* k = Require(*s, "CreationTime"); k != nullptr) {
    const std::string_view v = k->value;
    const size_t colon = v.find(':');
    auto digit = [&](size_t i) { return i < v.size() && v[i] >= '0' && v[i] <= '9'; };
    bool ok = (colon == 1 || colon == 2) && v.size() == colon + 5 && digit(0) && digit(colon - 1) &&
              digit(colon + 1) && digit(colon + 2) &&
              (v.substr(colon + 3) == "AM" || v.substr(colon + 3) == "PM");
    if (ok) {
      const int hour = colon == 1 ? v[0] - '0' : (v[0] - '0') * 10 + (v[1] - '0');
      ok = hour >= 1 && hour <= 12 && v[colon + 1] <= '5';
    }
    if (!ok)
      Report(EdsIssue::kBadValue, *s, *k, "expected hh:mm(AM|PM), e.g. 09:30AM");
  }
  if (const IniKey* k = Require(*s, "CreationDate"); k != nullptr) {
    const std::string& v = k->value;
    bool ok = v.size() == 10 && v[2] == '-' && v[5] == '-';
    for (size_t i : {0, 1, 3, 4, 6, 7, 8, 9})
      ok = ok && v[i] >= '0' && v[i] <= '9';
    if (ok) {
      const int month = (v[0] - '0') * 10 + (v[1] - '0');
      const int day = (v[3] - '0') * 10 + (v[4] - '0');
      ok = month >= 1 && month <= 12 && day >= 1 && day <= 31;
    }
    if (!ok)
      Report(EdsIssue::kBadValue, *s, *k, "expected mm-dd-yyyy, e.g. 01-31-2025");
  }
}

void Linter::CheckDeviceInfo() {
  const IniSection* s = Section("DeviceInfo");
  if (s == nullptr) {
    Report(EdsIssue::kMissingSection, "DeviceInfo", "", "required section missing", 0);
    return;
  }
  for (std::string_view key : {"VendorName", "ProductName", "OrderCode"}) {
    if (s->Find(key) == nullptr)
      Report(EdsIssue::kMissingKey, s->name, key, "required key missing", s->line);
  }
  // Identity: optional, but never empty (python int(x, 0) raises) and equal to 0x1018.
  const std::pair<std::string_view, std::string_view> identity[] = {
      {"VendorNumber", "1018sub1"}, {"ProductNumber", "1018sub2"}, {"RevisionNumber", "1018sub3"}};
  for (const auto& [key, sub_section] : identity) {
    const std::optional<uint64_t> v = RequireNumber(*s, key, 0xFFFFFFFF, /*required=*/false);
    const IniSection* sub = Section(sub_section);
    const IniKey* def = sub != nullptr ? sub->Find("DefaultValue") : nullptr;
    if (!v || def == nullptr)
      continue;
    const std::optional<Integer> d = ParseInteger(def->value, false);
    if (d && d->magnitude != *v) {
      Report(EdsIssue::kIdentityMismatch,
             *s,
             *s->Find(key),
             "differs from [" + std::string(sub_section) + "] DefaultValue=" + def->value);
    }
  }
  for (std::string_view key : {"BaudRate_10",
                               "BaudRate_20",
                               "BaudRate_50",
                               "BaudRate_125",
                               "BaudRate_250",
                               "BaudRate_500",
                               "BaudRate_800",
                               "BaudRate_1000",
                               "SimpleBootUpMaster",
                               "SimpleBootUpSlave",
                               "DynamicChannelsSupported",
                               "GroupMessaging",
                               "LSS_Supported"}) {
    RequireNumber(*s, key, 1);
  }
  RequireNumber(*s, "Granularity", 64);
  if (const std::optional<uint64_t> compact = RequireNumber(*s, "CompactPDO", 0xFF, false);
      compact && *compact != 0) {
    Report(EdsIssue::kBadValue,
           *s,
           *s->Find("CompactPDO"),
           "python-canopen ignores CompactPDO: give the PDO objects explicitly");
  }
  const std::optional<uint64_t> nr_rx = RequireNumber(*s, "NrOfRXPDO", 512);
  const std::optional<uint64_t> nr_tx = RequireNumber(*s, "NrOfTXPDO", 512);
  uint64_t rx = 0;
  uint64_t tx = 0;
  for (const IniSection& sec : sections_) {
    if (sec.name.size() != 4 || !IsUpperHex(sec.name))
      continue;
    const auto index = ParseHex16(sec.name);
    rx += (index >= 0x1400 && index <= 0x15FF) ? 1 : 0;
    tx += (index >= 0x1800 && index <= 0x19FF) ? 1 : 0;
  }
  if (nr_rx && *nr_rx != rx) {
    Report(EdsIssue::kPdoCountMismatch,
           *s,
           *s->Find("NrOfRXPDO"),
           "file has " + Str(rx) + " RPDO communication objects (0x1400-0x15FF)");
  }
  if (nr_tx && *nr_tx != tx) {
    Report(EdsIssue::kPdoCountMismatch,
           *s,
           *s->Find("NrOfTXPDO"),
           "file has " + Str(tx) + " TPDO communication objects (0x1800-0x19FF)");
  }
}

void Linter::CheckDummyUsage() {
  const IniSection* s = Section("DummyUsage");
  if (s == nullptr)
    return;
  // python-canopen reads all seven with getint() (base 10) once the section exists.
  for (int n = 1; n <= 7; ++n) {
    const std::string key = "Dummy000" + std::to_string(n);
    const IniKey* k = Require(*s, key);
    if (k != nullptr && k->value != "0" && k->value != "1")
      Report(EdsIssue::kBadValue, *s, *k, "expected 0 or 1 (decimal)");
  }
}

void Linter::CheckComments() {
  const IniSection* s = Section("Comments");
  if (s == nullptr)
    return;
  const std::optional<uint64_t> lines = RequireNumber(*s, "Lines", 0xFFFF);
  for (uint64_t n = 1; lines && n <= *lines; ++n) {
    const std::string key = "Line" + Str(n);
    if (s->Find(key) == nullptr)
      Report(EdsIssue::kMissingKey, s->name, key, "Lines=" + Str(*lines), s->line);
  }
}

void Linter::CheckObjectLists() {
  const std::string_view names[] = {"MandatoryObjects", "OptionalObjects", "ManufacturerObjects"};
  for (std::string_view list : names) {
    const IniSection* s = Section(list);
    if (s == nullptr) {
      if (list == "MandatoryObjects")
        Report(EdsIssue::kMissingSection, list, "", "required section missing", 0);
      continue;
    }
    const std::optional<uint64_t> count = RequireNumber(*s, "SupportedObjects", 0xFFFF);
    if (!count)
      continue;
    for (const IniKey& k : s->keys) {
      if (k.name == "SupportedObjects")
        continue;
      const std::optional<Integer> n = ParseInteger(k.name, false);
      if (!n || n->magnitude == 0) {
        Report(EdsIssue::kBadValue, *s, k, "unexpected key in an object list");
      } else if (n->magnitude > *count) {
        Report(
            EdsIssue::kObjectCountMismatch, *s, k, "entry beyond SupportedObjects=" + Str(*count));
      }
    }
    for (uint64_t n = 1; n <= *count; ++n) {
      const IniKey* k = s->Find(Str(n));
      if (k == nullptr) {
        Report(EdsIssue::kMissingListEntry,
               s->name,
               Str(n),
               "SupportedObjects=" + Str(*count) + " but entry " + Str(n) + " is missing",
               s->line);
        continue;
      }
      const std::optional<Integer> v = ParseInteger(k->value, false);
      if (!v || v->magnitude == 0 || v->magnitude > 0xFFFF) {
        Report(EdsIssue::kBadValue, *s, *k, "expected an object index, e.g. 0x1018");
        continue;
      }
      const auto index = static_cast<uint16_t>(v->magnitude);
      const bool mandatory = index == 0x1000 || index == 0x1001 || index == 0x1018;
      const bool manufacturer = index >= 0x2000 && index <= 0x5FFF;
      const std::string_view expected =
          mandatory ? "MandatoryObjects"
                    : (manufacturer ? "ManufacturerObjects" : "OptionalObjects");
      if (expected != list)
        Report(EdsIssue::kWrongList, *s, *k, "belongs in [" + std::string(expected) + "]");
      if (!listed_.emplace(index, std::string(list)).second) {
        Report(EdsIssue::kListedTwice, *s, *k, "already listed in [" + listed_[index] + "]");
        continue;
      }
      if (Section(Hex4(index)) == nullptr)
        Report(EdsIssue::kListedWithoutSection, *s, *k, "no section [" + Hex4(index) + "]");
    }
  }
  for (uint16_t index : {0x1000, 0x1001, 0x1018}) {
    if (listed_.count(index) == 0) {
      Report(EdsIssue::kMissingMandatoryObject,
             "MandatoryObjects",
             "",
             "0x" + Hex4(index) + " is not listed",
             0);
    }
  }
}

std::optional<uint16_t> Linter::CheckVarKeys(const IniSection& s) {
  Require(s, "ParameterName");
  std::optional<TypeInfo> type;
  std::optional<uint16_t> code;
  if (const IniKey* k = Require(s, "DataType"); k != nullptr) {
    const std::optional<Integer> v = ParseInteger(k->value, false);
    type = v ? LookupType(v->magnitude) : std::nullopt;
    if (!type) {
      Report(EdsIssue::kBadDataType, s, *k, "not a CiA 301 static data type code: " + k->value);
    } else {
      code = static_cast<uint16_t>(v->magnitude);
    }
  }
  if (const IniKey* k = Require(s, "AccessType"); k != nullptr) {
    std::string lower = k->value;
    std::transform(lower.begin(), lower.end(), lower.begin(), [](char c) {
      return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
    });
    if (lower != "ro" && lower != "wo" && lower != "rw" && lower != "rwr" && lower != "rww" &&
        lower != "const") {
      Report(EdsIssue::kBadAccessType, s, *k, "expected ro, wo, rw, rwr, rww or const");
    }
  }
  if (const IniKey* k = s.Find("PDOMapping"); k != nullptr && k->value != "0" && k->value != "1")
    Report(EdsIssue::kBadPdoMapping, s, *k, "expected 0 or 1");
  if (!type)
    return code;

  // Limits: numeric types only, no $NODEID (python-canopen cannot parse it there).
  std::optional<Value> limits[2];
  const std::string_view limit_keys[2] = {"LowLimit", "HighLimit"};
  for (int i = 0; i < 2; ++i) {
    const IniKey* k = s.Find(limit_keys[i]);
    if (k == nullptr)
      continue;
    if (type->kind == Kind::kVisible || type->kind == Kind::kHexBytes) {
      Report(EdsIssue::kBadLimit, s, *k, "limits on a string/domain type");
      continue;
    }
    std::string error;
    limits[i] = ParseNumber(*type, k->value, error);
    if (!limits[i])
      Report(EdsIssue::kBadLimit, s, *k, error + ": '" + k->value + "'");
  }
  if (limits[0] && limits[1] && CompareValues(*limits[0], *limits[1]) > 0)
    Report(EdsIssue::kLimitsInverted, s, *s.Find("LowLimit"), "LowLimit > HighLimit");

  const IniKey* def = s.Find("DefaultValue");
  if (def == nullptr)
    return code;
  std::string_view v = def->value;
  switch (type->kind) {
    case Kind::kVisible:
      return code;
    case Kind::kHexBytes:
      if (v.size() % 2 != 0 || !std::all_of(v.begin(), v.end(), IsHex))
        Report(EdsIssue::kBadDefaultValue, s, *def, "expected hex digit pairs, e.g. 01AB");
      return code;
    default:
      break;
  }
  if (v.empty()) {
    Report(EdsIssue::kEmptyValue, s, *def, "empty DefaultValue on a numeric type");
    return code;
  }
  bool relative = false;
  if (v.find(kNodeId) != std::string_view::npos) {
    if (type->kind != Kind::kInteger || v.substr(0, kNodeId.size() + 1) != "$NODEID+") {
      Report(EdsIssue::kBadDefaultValue,
             s,
             *def,
             "$NODEID only as '$NODEID+<number>' on integer types (lely reads only a leading "
             "$NODEID)");
      return code;
    }
    relative = true;
    v.remove_prefix(kNodeId.size() + 1);
  }
  std::string error;
  const std::optional<Value> value = ParseNumber(*type, v, error);
  if (!value) {
    Report(EdsIssue::kBadDefaultValue, s, *def, error + ": '" + def->value + "'");
    return code;
  }
  if (relative) {
    // The largest node-ID (127) must still fit the type.
    const Integer with_id{.negative = false, .magnitude = value->integer->magnitude + 127};
    if (value->integer->negative || !InRange(*type, with_id))
      Report(EdsIssue::kBadDefaultValue, s, *def, "overflows the type with node-ID 127");
    return code;
  }
  if ((limits[0] && CompareValues(*value, *limits[0]) < 0) ||
      (limits[1] && CompareValues(*value, *limits[1]) > 0)) {
    Report(EdsIssue::kDefaultOutOfRange, s, *def, "outside [LowLimit, HighLimit]");
  }
  return code;
}

void Linter::CheckObject(const IniSection& s, uint16_t index) {
  if (listed_.count(index) == 0) {
    Report(EdsIssue::kSectionNotListed, s.name, "", "in no object list: lely ignores it", s.line);
  }
  // Sub-index sections of this object, by canonical name.
  std::vector<const IniSection*> subs;
  const std::string prefix = s.name + "sub";
  for (const IniSection& other : sections_) {
    const std::string_view name = other.name;
    if (name.size() > prefix.size() && name.substr(0, prefix.size()) == prefix &&
        IsCanonicalSub(name.substr(prefix.size())) && Section(name) == &other) {
      subs.push_back(&other);
    }
  }
  uint64_t object_type = 0x7;  // DS306 4.6.3.2: no ObjectType means VAR
  if (const IniKey* k = s.Find("ObjectType"); k != nullptr) {
    const std::optional<Integer> v = ParseInteger(k->value, false);
    if (!v || (v->magnitude != 0x2 && v->magnitude != 0x7 && v->magnitude != 0x8 &&
               v->magnitude != 0x9)) {
      Report(EdsIssue::kBadObjectType, s, *k, "expected 0x7 (VAR), 0x8 (ARRAY) or 0x9 (RECORD)");
      return;
    }
    object_type = v->magnitude;
  }
  if (object_type == 0x7 || object_type == 0x2) {
    CheckVarKeys(s);
    if (!subs.empty())
      Report(EdsIssue::kSubOfVar, subs.front()->name, "", "sub-index of a VAR", subs.front()->line);
    return;
  }
  Require(s, "ParameterName");
  const IniKey* sub_number = s.Find("SubNumber");
  const IniKey* compact = s.Find("CompactSubObj");
  if ((sub_number != nullptr) == (compact != nullptr)) {
    Report(EdsIssue::kSubNumberAndCompactSubObj,
           s.name,
           "SubNumber",
           "an ARRAY/RECORD needs exactly one of SubNumber and CompactSubObj",
           s.line);
    return;
  }
  if (compact != nullptr) {
    if (object_type == 0x9) {
      Report(
          EdsIssue::kBadValue, s, *compact, "python-canopen supports CompactSubObj on ARRAY only");
    } else if (const std::optional<uint64_t> n = RequireNumber(s, "CompactSubObj", 0xFE); n) {
      CheckVarKeys(s);
    }
    return;
  }
  const std::optional<uint64_t> n = RequireNumber(s, "SubNumber", 0xFF);
  if (n && *n != subs.size()) {
    Report(EdsIssue::kSubNumberMismatch,
           s,
           *sub_number,
           "SubNumber=" + sub_number->value + " but " + Str(subs.size()) + " sub-index sections");
  }
  const IniSection* sub0 = Section(s.name + "sub0");
  if (sub0 == nullptr) {
    Report(EdsIssue::kMissingSubZero, s.name, "", "no [" + s.name + "sub0]", s.line);
  }
  for (const IniSection* sub : subs) {
    if (sub->line < s.line) {
      Report(EdsIssue::kSubBeforeParent,
             sub->name,
             "",
             "comes before [" + s.name + "] (python-canopen looks the parent up)",
             sub->line);
    }
    if (const IniKey* k = sub->Find("ObjectType"); k != nullptr) {
      const std::optional<Integer> v = ParseInteger(k->value, false);
      if (!v || v->magnitude != 0x7)
        Report(EdsIssue::kBadObjectType, *sub, *k, "a sub-index is a VAR: 0x7");
    }
    const std::optional<uint16_t> type = CheckVarKeys(*sub);
    if (sub == sub0 && type && *type != 0x0005) {
      Report(EdsIssue::kSubZeroNotUnsigned8,
             sub->name,
             "DataType",
             "sub 0 of an ARRAY/RECORD must be UNSIGNED8 (0x0005)",
             sub->Find("DataType")->line);
    }
  }
}

void Linter::CheckSections() {
  static const std::set<std::string_view> kKnown = {"FileInfo",
                                                    "DeviceInfo",
                                                    "DummyUsage",
                                                    "Comments",
                                                    "MandatoryObjects",
                                                    "OptionalObjects",
                                                    "ManufacturerObjects",
                                                    "DeviceComissioning"};
  for (size_t i = 0; i < sections_.size(); ++i) {
    const IniSection& s = sections_[i];
    if (by_name_.at(s.name) != i || kKnown.count(s.name) != 0)
      continue;  // duplicates were reported while parsing
    const std::string& name = s.name;
    const bool hex4 = name.size() >= 4 && std::all_of(name.begin(), name.begin() + 4, IsHex);
    if (hex4 && name.size() == 4) {
      if (!IsUpperHex(name)) {
        Report(
            EdsIssue::kBadSectionName, name, "", "write object sections in uppercase hex", s.line);
        continue;
      }
      CheckObject(s, ParseHex16(name));
      continue;
    }
    if (hex4 && name.size() > 7 &&
        (name.compare(4, 3, "sub") == 0 || name.compare(4, 3, "Sub") == 0 ||
         name.compare(4, 3, "SUB") == 0)) {
      const std::string_view sub(name.data() + 7, name.size() - 7);
      const bool canonical =
          IsUpperHex(name.substr(0, 4)) && name.compare(4, 3, "sub") == 0 && IsCanonicalSub(sub);
      if (!canonical) {
        Report(EdsIssue::kBadSectionName,
               name,
               "",
               "write sub-index sections as %04Xsub%X, sub 0..FE (e.g. 1A00sub1)",
               s.line);
        continue;
      }
      const IniSection* parent = Section(name.substr(0, 4));
      if (parent == nullptr)
        Report(EdsIssue::kSubWithoutParent, name, "", "no [" + name.substr(0, 4) + "]", s.line);
      continue;  // checked with its parent
    }
    if (hex4 && (name.substr(4) == "Name" || name.substr(4) == "Value"))
      continue;  // CompactSubObj names / DCF values
    Report(EdsIssue::kUnknownSection, name, "", "neither python-canopen nor lely reads it", s.line);
  }
}

}  // namespace

std::vector<EdsProblem> LintEds(std::string_view text) { return Linter(text).Run(); }

std::string_view EdsIssueName(EdsIssue issue) {
  switch (issue) {
    case EdsIssue::kSyntax:
      return "kSyntax";
    case EdsIssue::kBadCharacter:
      return "kBadCharacter";
    case EdsIssue::kDuplicateSection:
      return "kDuplicateSection";
    case EdsIssue::kDuplicateKey:
      return "kDuplicateKey";
    case EdsIssue::kMissingSection:
      return "kMissingSection";
    case EdsIssue::kMissingKey:
      return "kMissingKey";
    case EdsIssue::kEmptyValue:
      return "kEmptyValue";
    case EdsIssue::kBadValue:
      return "kBadValue";
    case EdsIssue::kBadSectionName:
      return "kBadSectionName";
    case EdsIssue::kUnknownSection:
      return "kUnknownSection";
    case EdsIssue::kSubWithoutParent:
      return "kSubWithoutParent";
    case EdsIssue::kSubBeforeParent:
      return "kSubBeforeParent";
    case EdsIssue::kSubOfVar:
      return "kSubOfVar";
    case EdsIssue::kBadObjectType:
      return "kBadObjectType";
    case EdsIssue::kBadDataType:
      return "kBadDataType";
    case EdsIssue::kBadAccessType:
      return "kBadAccessType";
    case EdsIssue::kBadDefaultValue:
      return "kBadDefaultValue";
    case EdsIssue::kBadPdoMapping:
      return "kBadPdoMapping";
    case EdsIssue::kBadLimit:
      return "kBadLimit";
    case EdsIssue::kLimitsInverted:
      return "kLimitsInverted";
    case EdsIssue::kDefaultOutOfRange:
      return "kDefaultOutOfRange";
    case EdsIssue::kSubNumberMismatch:
      return "kSubNumberMismatch";
    case EdsIssue::kSubNumberAndCompactSubObj:
      return "kSubNumberAndCompactSubObj";
    case EdsIssue::kMissingSubZero:
      return "kMissingSubZero";
    case EdsIssue::kSubZeroNotUnsigned8:
      return "kSubZeroNotUnsigned8";
    case EdsIssue::kObjectCountMismatch:
      return "kObjectCountMismatch";
    case EdsIssue::kMissingListEntry:
      return "kMissingListEntry";
    case EdsIssue::kListedWithoutSection:
      return "kListedWithoutSection";
    case EdsIssue::kSectionNotListed:
      return "kSectionNotListed";
    case EdsIssue::kListedTwice:
      return "kListedTwice";
    case EdsIssue::kWrongList:
      return "kWrongList";
    case EdsIssue::kMissingMandatoryObject:
      return "kMissingMandatoryObject";
    case EdsIssue::kIdentityMismatch:
      return "kIdentityMismatch";
    case EdsIssue::kPdoCountMismatch:
      return "kPdoCountMismatch";
  }
  return "kUnknown";
}

std::string ToString(const EdsProblem& p) {
  std::string out;
  if (p.line != 0)
    out += "line " + std::to_string(p.line) + ": ";
  out += "[" + p.section + "]";
  if (!p.key.empty())
    out += " " + p.key;
  out += ": ";
  out += EdsIssueName(p.issue);
  if (!p.detail.empty())
    out += ": " + p.detail;
  return out;
}

}  // namespace tvs::protocol::canopen
