#include "protocol/canopen/od_markdown.h"

#include <algorithm>
#include <vector>

#include "protocol/result.h"

namespace tvs::protocol::canopen {
namespace {

struct Area {
  std::string_view heading;
  uint16_t first;
  uint16_t last;
};

// CiA 301 §7.4.2 index ranges; "other" catches data types (0x0001-0x0FFF) and 0xA000-0xFFFF.
constexpr Area kAreas[] = {
    {"Communication profile area (0x1000-0x1FFF, CiA 301)", 0x1000, 0x1FFF},
    {"Manufacturer-specific area (0x2000-0x5FFF)", 0x2000, 0x5FFF},
    {"Device profile area (0x6000-0x9FFF, CiA 402)", 0x6000, 0x9FFF},
};

bool InAnyArea(uint16_t index) {
  return std::any_of(std::begin(kAreas), std::end(kAreas), [&](const Area& a) {
    return index >= a.first && index <= a.last;
  });
}

std::string Escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (c == '|')
      out += '\\';
    out += c;
  }
  return out;
}

std::string Hex(uint32_t v, int width) {
  static constexpr char kDigits[] = "0123456789ABCDEF";
  std::string out(static_cast<size_t>(width), '0');
  for (int i = width - 1; i >= 0; --i) {
    out[static_cast<size_t>(i)] = kDigits[v & 0xF];
    v >>= 4;
  }
  return out;
}

std::string_view ObjectTypeName(OdObjectType t) {
  switch (t) {
    case OdObjectType::kVar:
      return "VAR";
    case OdObjectType::kArray:
      return "ARRAY";
    case OdObjectType::kRecord:
      return "RECORD";
  }
  return "VAR";
}

std::string PdoCell(const OdEntry& e) {
  const bool t = CanMapToTpdo(e);
  const bool r = CanMapToRpdo(e);
  if (t && r)
    return "TPDO, RPDO";
  if (t)
    return "TPDO";
  if (r)
    return "RPDO";
  return "no";
}

std::string DefaultCell(const OdEntry& e, double value) {
  if (e.type == OdDataType::kVisibleString)
    return e.default_string.empty() ? "\"\"" : "\"" + Escape(e.default_string) + "\"";
  const std::string v = FormatEdsDefault(e, value);
  return v.empty() ? "(empty)" : "`" + v + "`";
}

std::string LimitsCell(const OdEntry& e) {
  if (!IsNumeric(e.type))
    return "";
  auto cell = [&](double v) { return "`" + FormatEdsNumber(e.type, v) + "`"; };
  if (e.low_limit && e.high_limit)
    return cell(*e.low_limit) + " .. " + cell(*e.high_limit);
  if (e.low_limit)
    return ">= " + cell(*e.low_limit);
  if (e.high_limit)
    return "<= " + cell(*e.high_limit);
  return "";
}

}  // namespace

std::string GenerateOdMarkdown(std::span<const OdEntry> table, const OdMarkdownOptions& options) {
  std::vector<const OdEntry*> rows;
  rows.reserve(table.size());
  for (const OdEntry& e : table)
    rows.push_back(&e);
  std::sort(rows.begin(), rows.end(), [](const OdEntry* a, const OdEntry* b) {
    return OdKeyLess(*a, *b);
  });
  for (size_t i = 1; i < rows.size(); ++i)
    GW_CHECK(OdKeyLess(*rows[i - 1], *rows[i]));  // no duplicates

  const bool with_notes = !options.notes.empty();
  auto note = [&](const OdEntry& e) -> std::string_view {
    for (const OdNote& n : options.notes) {
      if (n.index == e.index && n.sub == e.sub)
        return n.text;
    }
    return {};
  };
  auto default_of = [&](const OdEntry& e) {
    for (const EdsDefaultOverride& o : options.overrides) {
      if (o.index == e.index && o.sub == e.sub)
        return o.value;
    }
    return e.default_value;
  };

  std::string out;
  out += "# " + std::string(options.title) + "\n\n";
  out += "<!-- Generated file: do not edit. Regenerate with `" +
         std::string(options.generator_command) + "`. -->\n\n";
  out += "Generated from the object-dictionary table in the code by `" +
         std::string(options.generator_command) +
         "`; do not edit by hand. The EDS (`docs/tvs-gateway.eds`) comes from the same "
         "table.\n\n";
  out +=
      "Legend: Access as in CiA 306 (`ro`, `wo`, `rw`, `rwr` = read/write, TPDO-mappable, "
      "`rww` = read/write, RPDO-mappable, `const`). PDO: which PDO direction the entry may be "
      "mapped into. Default and limits are spelled as in the EDS; `$NODEID+x` means x plus "
      "the node-ID. Limits are inclusive.\n";

  auto write_area = [&](std::string_view heading, auto in_area) {
    bool any = false;
    for (const OdEntry* e : rows)
      any = any || in_area(e->index);
    if (!any)
      return;
    out += "\n## " + std::string(heading) + "\n\n";
    out += "| Index:Sub | Name | Type | Access | PDO | Default | Limits |";
    out += with_notes ? " Description |\n" : "\n";
    out += "|---|---|---|---|---|---|---|";
    out += with_notes ? "---|\n" : "\n";
    for (const OdEntry* e : rows) {
      if (!in_area(e->index))
        continue;
      std::string name = Escape(e->name);
      if (e->object_type != OdObjectType::kVar && e->sub == 0) {
        name = "**" + Escape(e->object_name.empty() ? e->name : e->object_name) + "** (" +
               std::string(ObjectTypeName(e->object_type)) + "): " + name;
      }
      out += "| 0x" + Hex(e->index, 4) + ":" + Hex(e->sub, 2) + " | " + name + " | " +
             std::string(DataTypeName(e->type)) + " | " + std::string(EdsAccessName(e->access)) +
             " | " + PdoCell(*e) + " | " + DefaultCell(*e, default_of(*e)) + " | " +
             LimitsCell(*e) + " |";
      if (with_notes)
        out += " " + Escape(note(*e)) + " |";
      out += "\n";
    }
  };
  for (const Area& a : kAreas) {
    write_area(a.heading, [&](uint16_t index) { return index >= a.first && index <= a.last; });
  }
  write_area("Other objects", [](uint16_t index) { return !InAnyArea(index); });
  return out;
}

}  // namespace tvs::protocol::canopen
