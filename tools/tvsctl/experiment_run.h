// tvsctl experiment / compare: the paper's positioning experiment (profile position moves of
// 1, 5, 15, 90, 360 degrees, five runs each) on one CiA 402 drive, or on several one after the
// other with their summaries side by side. The samples come from TPDO4 (statusword + position
// actual) when the drive lets it be mapped, else from SDO polling (docs/tvsctl.md
// "experiment"). The analysis of each move is the pure code of experiment.h.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "protocol/result.h"
#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {

struct ExperimentOptions {
  std::string moves_text = "1,5,15,90,360";  // --moves
  std::vector<double> moves_deg;             // parsed from moves_text
  int runs = 5;
  uint32_t counts_per_rev = 4096;
  std::optional<uint32_t> velocity_rpm;
  std::optional<uint32_t> acceleration_rpm_s;
  int sample_ms = 5;  // TPDO event timer, or SDO poll period
  bool sdo_poll = false;
  int settle_ms = 100;       // docs/simulator.md: count unchanged 100 ms ends the record
  int max_record_ms = 3000;  // ... or 3 s (settled = false)
  std::string csv_file;
  std::string plot_file;
};

/// Declares the options experiment and compare share (--moves, --runs, ...) on `c`.
void AddExperimentOptions(CLI::App* c, ExperimentOptions& eo);

/// Runs the experiment on the drives `node_texts` (one; with `compare` two or more), prints
/// the tables (or JSON) and writes --csv/--plot.
Result<void, Exit> RunExperimentCommand(Tool& tool,
                                        const std::vector<std::string>& node_texts,
                                        ExperimentOptions eo,
                                        bool compare);

}  // namespace tvs::tvsctl
