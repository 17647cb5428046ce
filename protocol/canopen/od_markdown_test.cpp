#include "protocol/canopen/od_markdown.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

namespace tvs::protocol::canopen {
namespace {

constexpr OdEntry kTable[] = {
    {.index = 0x1000,
     .name = "Device type",
     .access = OdAccess::kConst,
     .default_value = 0x00020192},
    OdHighestSubIndex(0x1200, OdObjectType::kRecord, "SDO server parameter", 1),
    {.index = 0x1200,
     .sub = 1,
     .name = "COB-ID client to server",
     .object_type = OdObjectType::kRecord,
     .default_value = 0x600,
     .default_adds_node_id = true},
    {.index = 0x2100,
     .name = "Gain | Kp",
     .type = OdDataType::kReal32,
     .access = OdAccess::kRw,
     .default_value = 1.5,
     .low_limit = 0},
    {.index = 0x2101,
     .name = "Label",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kRw,
     .default_string = "abc",
     .capacity = 8},
    {.index = 0x6060,
     .name = "Modes of operation",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRww,
     .pdo_mappable = true,
     .low_limit = -6,
     .high_limit = 10},
    {.index = 0x6041, .name = "Statusword", .type = OdDataType::kUnsigned16, .pdo_mappable = true},
};

// The exact document for kTable with default options.
constexpr std::string_view kGolden = R"md(# Object dictionary

<!-- Generated file: do not edit. Regenerate with `tvs-gatewayd --print-od-markdown`. -->

Generated from the object-dictionary table in the code by `tvs-gatewayd --print-od-markdown`; do not edit by hand. The EDS (`docs/tvs-gateway.eds`) comes from the same table.

Legend: Access as in CiA 306 (`ro`, `wo`, `rw`, `rwr` = read/write, TPDO-mappable, `rww` = read/write, RPDO-mappable, `const`). PDO: which PDO direction the entry may be mapped into. Default and limits are spelled as in the EDS; `$NODEID+x` means x plus the node-ID. Limits are inclusive.

## Communication profile area (0x1000-0x1FFF, CiA 301)

| Index:Sub | Name | Type | Access | PDO | Default | Limits |
|---|---|---|---|---|---|---|
| 0x1000:00 | Device type | UNSIGNED32 | const | no | `0x00020192` |  |
| 0x1200:00 | **SDO server parameter** (RECORD): Highest sub-index supported | UNSIGNED8 | ro | no | `1` |  |
| 0x1200:01 | COB-ID client to server | UNSIGNED32 | ro | no | `$NODEID+0x00000600` |  |

## Manufacturer-specific area (0x2000-0x5FFF)

| Index:Sub | Name | Type | Access | PDO | Default | Limits |
|---|---|---|---|---|---|---|
| 0x2100:00 | Gain \| Kp | REAL32 | rw | no | `1.5` | >= `0` |
| 0x2101:00 | Label | VISIBLE_STRING | rw | no | "abc" |  |

## Device profile area (0x6000-0x9FFF, CiA 402)

| Index:Sub | Name | Type | Access | PDO | Default | Limits |
|---|---|---|---|---|---|---|
| 0x6041:00 | Statusword | UNSIGNED16 | ro | TPDO | `0` |  |
| 0x6060:00 | Modes of operation | INTEGER8 | rww | RPDO | `0` | `-6` .. `10` |
)md";

TEST(OdMarkdown, GenerateOdMarkdown_SmallTable_MatchesGolden) {
  EXPECT_EQ(GenerateOdMarkdown(kTable), kGolden);
}

TEST(OdMarkdown, GenerateOdMarkdown_RowsInAnyOrder_SameOutput) {
  std::vector<OdEntry> reversed(std::begin(kTable), std::end(kTable));
  std::reverse(reversed.begin(), reversed.end());
  EXPECT_EQ(GenerateOdMarkdown(reversed), kGolden);
}

TEST(OdMarkdown, Notes_AddDescriptionColumnAndEscapePipes) {
  const OdNote notes[] = {{.index = 0x6041, .sub = 0, .text = "CiA 402 | bit 10 = target reached"}};
  const std::string md = GenerateOdMarkdown(kTable, OdMarkdownOptions{.notes = notes});
  EXPECT_THAT(md,
              ::testing::HasSubstr("| Index:Sub | Name | Type | Access | PDO | Default | Limits "
                                   "| Description |\n|---|---|---|---|---|---|---|---|\n"));
  EXPECT_THAT(md,
              ::testing::HasSubstr("| 0x6041:00 | Statusword | UNSIGNED16 | ro | TPDO | `0` |  | "
                                   "CiA 402 \\| bit 10 = target reached |\n"));
  EXPECT_THAT(md,
              ::testing::HasSubstr("| 0x1000:00 | Device type | UNSIGNED32 | const | no | "
                                   "`0x00020192` |  |  |\n"));
}

TEST(OdMarkdown, OptionsAndOverrides_ChangeHeaderAndDefault) {
  const EdsDefaultOverride overrides[] = {{.index = 0x6060, .sub = 0, .value = 1}};
  const std::string md = GenerateOdMarkdown(
      kTable,
      OdMarkdownOptions{.title = "TVS OD", .generator_command = "gen", .overrides = overrides});
  EXPECT_THAT(md,
              ::testing::StartsWith("# TVS OD\n\n<!-- Generated file: do not edit. Regenerate "
                                    "with `gen`. -->\n"));
  EXPECT_THAT(md, ::testing::HasSubstr("| rww | RPDO | `1` | `-6` .. `10` |\n"));
}

TEST(OdMarkdown, EmptyAreasLeftOut_OtherIndicesInOwnSection) {
  constexpr OdEntry kRows[] = {
      {.index = 0xA000, .name = "Beyond profiles", .type = OdDataType::kUnsigned8},
      {.index = 0x1017,
       .name = "Producer heartbeat time",
       .type = OdDataType::kUnsigned16,
       .access = OdAccess::kRw,
       .high_limit = 60000},
      {.index = 0x2200,
       .name = "Both ways",
       .type = OdDataType::kUnsigned8,
       .access = OdAccess::kRw,
       .pdo_mappable = true},
  };
  const std::string md = GenerateOdMarkdown(kRows);
  EXPECT_THAT(md, ::testing::Not(::testing::HasSubstr("Device profile area")));
  EXPECT_THAT(md, ::testing::HasSubstr("| rw | no | `0` | <= `60000` |\n"));
  EXPECT_THAT(md, ::testing::HasSubstr("| 0x2200:00 | Both ways | UNSIGNED8 | rw | TPDO, RPDO |"));
  EXPECT_THAT(
      md,
      ::testing::EndsWith("## Other objects\n\n"
                          "| Index:Sub | Name | Type | Access | PDO | Default | Limits |\n"
                          "|---|---|---|---|---|---|---|\n"
                          "| 0xA000:00 | Beyond profiles | UNSIGNED8 | ro | no | `0` |  |\n"));
}

}  // namespace
}  // namespace tvs::protocol::canopen
