#include "tools/tvsctl/eds_names.h"

#include <cctype>
#include <charconv>
#include <cstdio>
#include <map>

namespace tvs::tvsctl {

extern const char kBuiltinEds[];

namespace {

std::string_view Trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) {
    s.remove_prefix(1);
  }
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) {
    s.remove_suffix(1);
  }
  return s;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

std::optional<uint32_t> ParseHex(std::string_view s) {
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
  }
  if (s.empty()) {
    return std::nullopt;
  }
  uint32_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 16);
  if (ec != std::errc() || p != s.data() + s.size()) {
    return std::nullopt;
  }
  return v;
}

/// Decimal or 0x-hex, with an optional '-'.
std::optional<int64_t> ParseInteger(std::string_view s) {
  s = Trim(s);
  bool negative = false;
  if (!s.empty() && s[0] == '-') {
    negative = true;
    s.remove_prefix(1);
  }
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    base = 16;
    s.remove_prefix(2);
  }
  if (s.empty()) {
    return std::nullopt;
  }
  uint64_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  if (ec != std::errc() || p != s.data() + s.size() || v > 0xFFFFFFFFull + 1) {
    return std::nullopt;
  }
  return negative ? -static_cast<int64_t>(v) : static_cast<int64_t>(v);
}

struct Section {
  uint16_t index = 0;
  std::optional<uint8_t> sub;
  std::string name;
  uint16_t data_type = 0;
  uint8_t object_type = 7;
};

std::optional<Section> ParseSectionName(std::string_view s) {
  // "1018" or "1018sub2" (CiA 306 section names).
  if (s.size() < 4) {
    return std::nullopt;
  }
  auto index = ParseHex(s.substr(0, 4));
  if (!index || s.substr(0, 2) == "0x") {
    return std::nullopt;
  }
  Section sec;
  sec.index = static_cast<uint16_t>(*index);
  if (s.size() == 4) {
    return sec;
  }
  const std::string rest = Lower(s.substr(4));
  if (rest.rfind("sub", 0) != 0) {
    return std::nullopt;
  }
  auto sub = ParseHex(std::string_view(rest).substr(3));
  if (!sub || *sub > 0xFF) {
    return std::nullopt;
  }
  sec.sub = static_cast<uint8_t>(*sub);
  return sec;
}

std::string Hex(uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

}  // namespace

std::string_view Name(ValueType t) {
  switch (t) {
    case ValueType::kU8:
      return "u8";
    case ValueType::kU16:
      return "u16";
    case ValueType::kU32:
      return "u32";
    case ValueType::kI8:
      return "i8";
    case ValueType::kI16:
      return "i16";
    case ValueType::kI32:
      return "i32";
    case ValueType::kStr:
      return "str";
    case ValueType::kHex:
      return "hex";
    case ValueType::kAuto:
      break;
  }
  return "auto";
}

std::optional<ValueType> ParseValueType(std::string_view text) {
  for (ValueType t : {ValueType::kU8,
                      ValueType::kU16,
                      ValueType::kU32,
                      ValueType::kI8,
                      ValueType::kI16,
                      ValueType::kI32,
                      ValueType::kStr,
                      ValueType::kHex,
                      ValueType::kAuto}) {
    if (Name(t) == text) {
      return t;
    }
  }
  return std::nullopt;
}

ValueType ValueTypeOf(uint16_t data_type) {
  switch (data_type) {
    case 0x0001:  // BOOLEAN
    case 0x0005:
      return ValueType::kU8;
    case 0x0002:
      return ValueType::kI8;
    case 0x0003:
      return ValueType::kI16;
    case 0x0004:
      return ValueType::kI32;
    case 0x0006:
      return ValueType::kU16;
    case 0x0007:
      return ValueType::kU32;
    case 0x0009:
      return ValueType::kStr;
    case 0x000A:
    case 0x000F:
      return ValueType::kHex;
    default:
      return ValueType::kAuto;
  }
}

std::string NormalizeName(std::string_view name) {
  std::string out;
  for (char c : name) {
    if (c == ' ' || c == '-' || c == '_' || c == '\t') {
      continue;
    }
    out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

EdsNames EdsNames::Parse(std::string_view text) {
  std::vector<Section> sections;
  bool in_object = false;
  while (!text.empty()) {
    const size_t eol = text.find('\n');
    std::string_view line = Trim(text.substr(0, eol));
    text = eol == std::string_view::npos ? std::string_view() : text.substr(eol + 1);
    if (line.empty() || line[0] == ';') {
      continue;
    }
    if (line.front() == '[' && line.back() == ']') {
      auto sec = ParseSectionName(line.substr(1, line.size() - 2));
      in_object = sec.has_value();
      if (sec) {
        sections.push_back(*sec);
      }
      continue;
    }
    const size_t eq = line.find('=');
    if (!in_object || eq == std::string_view::npos) {
      continue;
    }
    const std::string key = Lower(Trim(line.substr(0, eq)));
    const std::string_view value = Trim(line.substr(eq + 1));
    if (key == "parametername") {
      sections.back().name = std::string(value);
    } else if (key == "datatype") {
      sections.back().data_type = static_cast<uint16_t>(ParseHex(value).value_or(0));
    } else if (key == "objecttype") {
      sections.back().object_type = static_cast<uint8_t>(ParseHex(value).value_or(7));
    }
  }
  std::map<uint16_t, std::string> parent_names;
  EdsNames names;
  for (const Section& s : sections) {
    if (!s.sub) {
      parent_names[s.index] = s.name;
      const bool parent = s.object_type == 0x8 || s.object_type == 0x9;
      names.objects_.push_back(EdsObject{s.index, 0, s.name, s.data_type, parent});
    }
  }
  for (const Section& s : sections) {
    if (s.sub) {
      names.objects_.push_back(
          EdsObject{s.index, *s.sub, parent_names[s.index] + "." + s.name, s.data_type, false});
    }
  }
  return names;
}

const EdsNames& EdsNames::Builtin() {
  static const EdsNames names = Parse(kBuiltinEds);
  return names;
}

Result<EdsObject, std::string> EdsNames::Find(std::string_view name) const {
  const std::string key = NormalizeName(name);
  const EdsObject* sub_match = nullptr;
  int sub_matches = 0;
  for (const EdsObject& o : objects_) {
    if (o.is_parent) {
      continue;
    }
    if (NormalizeName(o.name) == key) {
      return o;
    }
    const size_t dot = o.name.find('.');
    if (dot != std::string::npos && NormalizeName(o.name.substr(dot + 1)) == key) {
      sub_match = &o;
      ++sub_matches;
    }
  }
  if (sub_matches == 1) {
    return *sub_match;
  }
  if (sub_matches > 1) {
    return Unexpected(std::string("object name '") + std::string(name) +
                      "' is ambiguous; use '<record>.<sub>' or INDEX:SUB");
  }
  return Unexpected(std::string("no object named '") + std::string(name) + "' in the EDS");
}

const EdsObject* EdsNames::Find(uint16_t index, uint8_t sub) const {
  for (const EdsObject& o : objects_) {
    if (o.index == index && o.sub == sub && !o.is_parent) {
      return &o;
    }
  }
  return nullptr;
}

std::optional<std::pair<uint16_t, uint8_t>> ParseIndexSub(std::string_view text) {
  const size_t colon = text.find(':');
  auto index = ParseHex(text.substr(0, colon));
  if (!index || *index > 0xFFFF) {
    return std::nullopt;
  }
  uint32_t sub = 0;
  if (colon != std::string_view::npos) {
    auto s = ParseHex(text.substr(colon + 1));
    if (!s || *s > 0xFF) {
      return std::nullopt;
    }
    sub = *s;
  }
  return std::make_pair(static_cast<uint16_t>(*index), static_cast<uint8_t>(sub));
}

Result<std::vector<uint8_t>, std::string> EncodeValue(ValueType type, std::string_view text) {
  auto integer =
      [&](int64_t lo, int64_t hi, size_t size) -> Result<std::vector<uint8_t>, std::string> {
    auto v = ParseInteger(text);
    if (!v || *v < lo || *v > hi) {
      return Unexpected("value '" + std::string(text) + "' is not a " + std::string(Name(type)) +
                        " (" + std::to_string(lo) + ".." + std::to_string(hi) + ")");
    }
    std::vector<uint8_t> out(size);
    const uint64_t u = static_cast<uint64_t>(*v);
    for (size_t i = 0; i < size; ++i) {
      out[i] = static_cast<uint8_t>(u >> (8 * i));
    }
    return out;
  };
  switch (type) {
    case ValueType::kU8:
      return integer(0, 0xFF, 1);
    case ValueType::kU16:
      return integer(0, 0xFFFF, 2);
    case ValueType::kU32:
      return integer(0, 0xFFFFFFFFll, 4);
    case ValueType::kI8:
      return integer(-128, 127, 1);
    case ValueType::kI16:
      return integer(-32768, 32767, 2);
    case ValueType::kI32:
      return integer(-2147483648ll, 2147483647ll, 4);
    case ValueType::kStr:
      return std::vector<uint8_t>(text.begin(), text.end());
    case ValueType::kHex: {
      std::string digits;
      for (char c : text) {
        if (c != ' ' && c != '.' && c != ':') {
          digits += c;
        }
      }
      if (digits.size() % 2 != 0) {
        return Unexpected("hex value '" + std::string(text) + "' has an odd number of digits");
      }
      std::vector<uint8_t> out;
      for (size_t i = 0; i < digits.size(); i += 2) {
        auto b = ParseHex(std::string_view(digits).substr(i, 2));
        if (!b || digits[i] == 'x' || digits[i + 1] == 'x') {
          return Unexpected("hex value '" + std::string(text) + "' has a non-hex digit");
        }
        out.push_back(static_cast<uint8_t>(*b));
      }
      return out;
    }
    case ValueType::kAuto:
      break;
  }
  return Unexpected(std::string("writing needs --type (u8|u16|u32|i8|i16|i32|str|hex)"));
}

std::string FormatValue(ValueType type, const std::vector<uint8_t>& bytes) {
  auto le = [&] {
    uint32_t v = 0;
    for (size_t i = 0; i < bytes.size() && i < 4; ++i) {
      v |= static_cast<uint32_t>(bytes[i]) << (8 * i);
    }
    return v;
  };
  auto hex_bytes = [&] {
    std::string out;
    for (uint8_t b : bytes) {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%02X", b);
      if (!out.empty()) {
        out += ' ';
      }
      out += buf;
    }
    return out;
  };
  switch (type) {
    case ValueType::kU8:
      return std::to_string(le() & 0xFF) + " (" + Hex(le() & 0xFF, 2) + ")";
    case ValueType::kU16:
      return std::to_string(le() & 0xFFFF) + " (" + Hex(le() & 0xFFFF, 4) + ")";
    case ValueType::kU32:
      return std::to_string(le()) + " (" + Hex(le(), 8) + ")";
    case ValueType::kI8:
      return std::to_string(static_cast<int8_t>(le()));
    case ValueType::kI16:
      return std::to_string(static_cast<int16_t>(le()));
    case ValueType::kI32:
      return std::to_string(static_cast<int32_t>(le()));
    case ValueType::kStr:
      return std::string(bytes.begin(), bytes.end());
    case ValueType::kHex:
      return hex_bytes();
    case ValueType::kAuto:
      break;
  }
  if (bytes.size() == 1) {
    return FormatValue(ValueType::kU8, bytes);
  }
  if (bytes.size() == 2) {
    return FormatValue(ValueType::kU16, bytes);
  }
  if (bytes.size() == 4) {
    return FormatValue(ValueType::kU32, bytes);
  }
  bool printable = !bytes.empty();
  for (uint8_t b : bytes) {
    printable = printable && b >= 0x20 && b < 0x7F;
  }
  return printable ? FormatValue(ValueType::kStr, bytes) : hex_bytes();
}

}  // namespace tvs::tvsctl
