#include "protocol/canopen/eds.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>

#include "protocol/result.h"

namespace tvs::protocol::canopen {
namespace {

// Uppercase hex of `v`, zero-padded to `width` digits.
std::string Hex(uint32_t v, int width) {
  char buf[16];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, 16);
  std::string digits(buf, r.ptr);
  std::transform(digits.begin(), digits.end(), digits.begin(), [](char c) {
    return (c >= 'a' && c <= 'f') ? static_cast<char>(c - 'a' + 'A') : c;
  });
  if (static_cast<int>(digits.size()) < width)
    digits.insert(0, static_cast<size_t>(width) - digits.size(), '0');
  return digits;
}

std::string Decimal(int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

enum class EdsList : uint8_t { kMandatory, kOptional, kManufacturer };

// CiA 306 §4.5.2: 0x1000, 0x1001 and 0x1018 are the mandatory objects; 0x2000-0x5FFF is the
// manufacturer segment; everything else (communication, profiles) is optional.
EdsList ListOf(uint16_t index) {
  if (index == 0x1000 || index == 0x1001 || index == 0x1018)
    return EdsList::kMandatory;
  if (index >= 0x2000 && index <= 0x5FFF)
    return EdsList::kManufacturer;
  return EdsList::kOptional;
}

struct Writer {
  std::string out;
  void Section(std::string_view name) {
    if (!out.empty())
      out += '\n';
    out += '[';
    out += name;
    out += "]\n";
  }
  void Key(std::string_view key, std::string_view value) {
    out += key;
    out += '=';
    out += value;
    out += '\n';
  }
};

// One object: its rows (consecutive, same index, sorted by sub).
struct ObjectRows {
  uint16_t index = 0;
  std::vector<const OdEntry*> rows;
};

double DefaultOf(const OdEntry& e, std::span<const EdsDefaultOverride> overrides) {
  for (const EdsDefaultOverride& o : overrides) {
    if (o.index == e.index && o.sub == e.sub)
      return o.value;
  }
  return e.default_value;
}

void WriteVarKeys(Writer& w, const OdEntry& e, double default_value) {
  w.Key("ParameterName", e.name);
  w.Key("ObjectType", "0x7");
  w.Key("DataType", "0x" + Hex(static_cast<uint16_t>(e.type), 4));
  w.Key("AccessType", EdsAccessName(e.access));
  const std::string def = FormatEdsDefault(e, default_value);
  if (!def.empty() || IsNumeric(e.type))
    w.Key("DefaultValue", def);
  w.Key("PDOMapping", e.pdo_mappable ? "1" : "0");
  if (IsNumeric(e.type) && e.low_limit.has_value())
    w.Key("LowLimit", FormatEdsNumber(e.type, *e.low_limit));
  if (IsNumeric(e.type) && e.high_limit.has_value())
    w.Key("HighLimit", FormatEdsNumber(e.type, *e.high_limit));
}

void WriteObject(Writer& w, const ObjectRows& obj, std::span<const EdsDefaultOverride> overrides) {
  const OdEntry& first = *obj.rows.front();
  if (first.object_type == OdObjectType::kVar) {
    w.Section(EdsObjectSection(obj.index));
    WriteVarKeys(w, first, DefaultOf(first, overrides));
    return;
  }
  w.Section(EdsObjectSection(obj.index));
  // The whole object's name lives on sub 0 (od_types.h); Build guarantees sub 0 exists.
  w.Key("ParameterName", first.object_name.empty() ? first.name : first.object_name);
  w.Key("ObjectType", first.object_type == OdObjectType::kArray ? "0x8" : "0x9");
  w.Key("SubNumber", "0x" + Hex(static_cast<uint32_t>(obj.rows.size()), 1));
  for (const OdEntry* e : obj.rows) {
    w.Section(EdsSubSection(e->index, e->sub));
    WriteVarKeys(w, *e, DefaultOf(*e, overrides));
  }
}

const OdEntry* FindRow(std::span<const OdEntry> table, uint16_t index, uint8_t sub) {
  for (const OdEntry& e : table) {
    if (e.index == index && e.sub == sub)
      return &e;
  }
  return nullptr;
}

}  // namespace

std::string EdsObjectSection(uint16_t index) { return Hex(index, 4); }

std::string EdsSubSection(uint16_t index, uint8_t sub) {
  return Hex(index, 4) + "sub" + Hex(sub, 1);
}

std::string FormatEdsNumber(OdDataType type, double value) {
  GW_CHECK(IsNumeric(type));
  switch (type) {
    case OdDataType::kUnsigned32:
      return "0x" + Hex(static_cast<uint32_t>(static_cast<int64_t>(std::trunc(value))), 8);
    case OdDataType::kReal32: {
      char buf[32];
      const auto r = std::to_chars(buf, buf + sizeof(buf), static_cast<float>(value));
      return std::string(buf, r.ptr);
    }
    default:
      return Decimal(static_cast<int64_t>(std::trunc(value)));
  }
}

std::string FormatEdsDefault(const OdEntry& entry, double value) {
  switch (entry.type) {
    case OdDataType::kVisibleString:
      return std::string(entry.default_string);
    case OdDataType::kOctetString:
    case OdDataType::kDomain: {
      // python-canopen: bytes.fromhex(); lely: lex_hex. Pairs without separators suit both.
      std::string hex;
      for (char c : entry.default_string)
        hex += Hex(static_cast<uint8_t>(c), 2);
      return hex;
    }
    default:
      break;
  }
  std::string number = FormatEdsNumber(entry.type, value);
  return entry.default_adds_node_id ? "$NODEID+" + number : number;
}

std::string GenerateEds(const EdsDeviceInfo& info,
                        std::span<const OdEntry> table,
                        std::span<const EdsDefaultOverride> overrides) {
  std::vector<const OdEntry*> sorted;
  sorted.reserve(table.size());
  for (const OdEntry& e : table)
    sorted.push_back(&e);
  std::sort(sorted.begin(), sorted.end(), [](const OdEntry* a, const OdEntry* b) {
    return OdKeyLess(*a, *b);
  });
  std::vector<ObjectRows> objects;
  for (size_t i = 0; i < sorted.size(); ++i) {
    GW_CHECK(i == 0 || OdKeyLess(*sorted[i - 1], *sorted[i]));  // no duplicates
    if (objects.empty() || objects.back().index != sorted[i]->index)
      objects.push_back(ObjectRows{.index = sorted[i]->index, .rows = {}});
    objects.back().rows.push_back(sorted[i]);
  }
  for (const EdsDefaultOverride& o : overrides) {
    const OdEntry* e = FindRow(table, o.index, o.sub);
    GW_CHECK(e != nullptr && IsNumeric(e->type));
  }

  size_t rpdo_count = 0;
  size_t tpdo_count = 0;
  for (const ObjectRows& obj : objects) {
    rpdo_count += (obj.index >= 0x1400 && obj.index <= 0x15FF) ? 1 : 0;
    tpdo_count += (obj.index >= 0x1800 && obj.index <= 0x19FF) ? 1 : 0;
  }

  Writer w;
  w.Section("FileInfo");
  w.Key("FileName", info.file_name);
  w.Key("FileVersion", Decimal(info.file_version));
  w.Key("FileRevision", Decimal(info.file_revision));
  w.Key("EDSVersion", "4.0");
  w.Key("Description", info.description);
  w.Key("CreationTime", info.creation_time);
  w.Key("CreationDate", info.creation_date);
  w.Key("CreatedBy", info.created_by);

  w.Section("DeviceInfo");
  w.Key("VendorName", info.vendor_name);
  // python-canopen int(x, 0) raises on an empty value: a missing 0x1018 row leaves the key
  // out instead of writing "VendorNumber=" (docs/canopen.md, EDS choices).
  auto identity_key = [&](std::string_view key, uint8_t sub) {
    const OdEntry* e = FindRow(table, 0x1018, sub);
    if (e != nullptr && e->type == OdDataType::kUnsigned32)
      w.Key(key, FormatEdsNumber(OdDataType::kUnsigned32, DefaultOf(*e, overrides)));
  };
  identity_key("VendorNumber", 1);
  w.Key("ProductName", info.product_name);
  identity_key("ProductNumber", 2);
  identity_key("RevisionNumber", 3);
  w.Key("OrderCode", info.order_code);
  const EdsBaudRates& b = info.baud_rates;
  const std::pair<std::string_view, bool> rates[] = {{"BaudRate_10", b.kbit_10},
                                                     {"BaudRate_20", b.kbit_20},
                                                     {"BaudRate_50", b.kbit_50},
                                                     {"BaudRate_125", b.kbit_125},
                                                     {"BaudRate_250", b.kbit_250},
                                                     {"BaudRate_500", b.kbit_500},
                                                     {"BaudRate_800", b.kbit_800},
                                                     {"BaudRate_1000", b.kbit_1000}};
  for (const auto& [key, on] : rates)
    w.Key(key, on ? "1" : "0");
  w.Key("SimpleBootUpMaster", "0");
  w.Key("SimpleBootUpSlave", "1");
  w.Key("Granularity", "8");  // PDO mapping in whole bytes (pdo.h CheckMapEntry)
  w.Key("DynamicChannelsSupported", "0");
  w.Key("CompactPDO", "0");
  w.Key("GroupMessaging", "0");
  w.Key("NrOfRXPDO", Decimal(static_cast<int64_t>(rpdo_count)));
  w.Key("NrOfTXPDO", Decimal(static_cast<int64_t>(tpdo_count)));
  w.Key("LSS_Supported", "0");

  // python-canopen reads all seven with getint() (base 10) once the section exists.
  w.Section("DummyUsage");
  for (int n = 1; n <= 7; ++n)
    w.Key("Dummy000" + Decimal(n), ((info.dummy_usage >> n) & 1) != 0 ? "1" : "0");

  if (!info.comments.empty()) {
    w.Section("Comments");
    w.Key("Lines", Decimal(static_cast<int64_t>(info.comments.size())));
    for (size_t i = 0; i < info.comments.size(); ++i)
      w.Key("Line" + Decimal(static_cast<int64_t>(i + 1)), info.comments[i]);
  }

  const std::pair<std::string_view, EdsList> lists[] = {
      {"MandatoryObjects", EdsList::kMandatory},
      {"OptionalObjects", EdsList::kOptional},
      {"ManufacturerObjects", EdsList::kManufacturer}};
  for (const auto& [name, list] : lists) {
    std::vector<const ObjectRows*> members;
    for (const ObjectRows& obj : objects) {
      if (ListOf(obj.index) == list)
        members.push_back(&obj);
    }
    w.Section(name);
    w.Key("SupportedObjects", Decimal(static_cast<int64_t>(members.size())));
    for (size_t i = 0; i < members.size(); ++i)
      w.Key(Decimal(static_cast<int64_t>(i + 1)), "0x" + Hex(members[i]->index, 4));
    for (const ObjectRows* obj : members)
      WriteObject(w, *obj, overrides);
  }
  return std::move(w.out);
}

std::vector<EdsDefaultOverride> DefaultOverridesFrom(const ObjectDictionary& od, uint8_t node_id) {
  std::vector<EdsDefaultOverride> out;
  for (const OdEntry& e : od.entries()) {
    if (!IsNumeric(e.type))
      continue;
    // What a master would read (read hooks run: e.g. 0x1003 sub 0 = the number of errors,
    // not the table's highest sub-index); the stored bytes where the read is refused.
    const Result<OdBytes, SdoAbort> read = od.Read(e.index, e.sub);
    const std::span<const uint8_t> stored = od.GetBytes(e.index, e.sub);
    const std::vector<uint8_t> bytes =
        read.has_value() ? read.value() : std::vector<uint8_t>(stored.begin(), stored.end());
    if (bytes.size() != FixedSize(e.type))
      continue;
    double value = DecodeOdNumber(e.type, bytes.data());
    if (e.default_adds_node_id)
      value -= node_id;
    // Compare in the type's own encoding, so REAL32 rounding is not a difference.
    uint8_t a[4] = {};
    uint8_t b[4] = {};
    EncodeOdNumber(e.type, value, a);
    EncodeOdNumber(e.type, e.default_value, b);
    if (!std::equal(a, a + FixedSize(e.type), b))
      out.push_back(EdsDefaultOverride{.index = e.index, .sub = e.sub, .value = value});
  }
  return out;
}

}  // namespace tvs::protocol::canopen
