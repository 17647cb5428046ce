// The object-dictionary reference document (docs/object-dictionary.md), generated from the
// same table as the EDS (eds.h), so the two never disagree with the code (docs/architecture.md:
// the object dictionary has one source).
//
// Layout: a title, a "generated, do not edit" note naming the command, a legend, then one
// section per area that has rows (communication 0x1000-0x1FFF, manufacturer 0x2000-0x5FFF,
// device profile 0x6000-0x9FFF, other) with one table row per sub-index:
//   | Index:Sub | Name | Type | Access | PDO | Default | Limits | [Description] |
// Values are spelled as in the EDS (FormatEdsNumber / FormatEdsDefault), so a reader can
// match the two files. The Description column appears only when notes are given.
//
// Regenerate with: build/bin/tvs-gatewayd --print-od-markdown > docs/object-dictionary.md
// (the command name is the caller's: it is printed in the header from OdMarkdownOptions).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "protocol/canopen/eds.h"
#include "protocol/canopen/od_types.h"

namespace tvs::protocol::canopen {

/// A description for one row of the table (OdEntry has no description field).
struct OdNote {
  uint16_t index = 0;
  uint8_t sub = 0;
  std::string_view text{};
};

struct OdMarkdownOptions {
  std::string_view title = "Object dictionary";
  /// The command that regenerates the file, printed in the header.
  std::string_view generator_command = "tvs-gatewayd --print-od-markdown";
  /// Optional per-row descriptions; a (index, sub) without a note gets an empty cell.
  std::span<const OdNote> notes{};
  /// Defaults that differ from the table (same meaning as for GenerateEds()).
  std::span<const EdsDefaultOverride> overrides{};
};

/// Generates the Markdown reference for `table` (any order; sorted by (index, sub) here).
/// '|' in names and notes is escaped. Precondition (GW_CHECK): no duplicate (index, sub).
std::string GenerateOdMarkdown(std::span<const OdEntry> table,
                               const OdMarkdownOptions& options = {});

}  // namespace tvs::protocol::canopen
