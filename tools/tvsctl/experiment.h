// The paper's positioning experiment as a CAN master runs it on any CiA 402 drive (tvsctl
// experiment / compare, docs/tvsctl.md). This part is pure: it turns the samples recorded
// during one move (time from the set-point, position actual 0x6064) into the Table 3 figures,
// and sums a series up (Table 4). main.cpp does the bus work.
//
// Definitions: the same as docs/simulator.md "Definitions" (sim/experiment.h), with the
// master's view in place of the chip's:
//  * Nr = round(φr · counts_per_rev / 360), ties away from zero; positions are counted from
//    the position actual read just before the set-point (the move's start, "0" in the paper).
//  * Nm = position actual (0x6064, read by SDO) at the end of the record; error = Nm − Nr,
//    relative error = |Nm − Nr| / |Nr| · 100 %.
//  * Record: from the set-point (the controlword write with bit 4, the master's "STT") until
//    the motion is over (target reached, or position demand 0x6062 = target) and the position
//    has not changed for the settle window (100 ms), or 3 s passed (settled = false).
//  * Positioning time: from the set-point to the first sample of the final run of samples
//    within Nm ± band (1 count) that lasts to the end of the record. Resolution: the sample
//    period (TPDO event timer or SDO poll), not the chip's 256 µs.
//  * Overshoot: max(0, max over the record of sgn(Nr)·(N(t) − Nr)) counts.
// The computation itself is sim/experiment.cpp's (not exported there, so restated here on the
// master's samples; ExperimentAnalysis tests pin it with the same cases).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace tvs::tvsctl {

/// One position sample of a move: time since the set-point and counts since the move's start.
struct MoveSample {
  double time_ms = 0.0;
  int32_t counts = 0;
};

struct MoveMetrics {
  double target_deg = 0.0;  // φr
  int run = 0;
  int32_t nr = 0;
  int32_t nm = 0;
  int32_t error_counts = 0;  // nm − nr
  double error_pct = 0.0;
  double positioning_time_ms = 0.0;
  int32_t overshoot_counts = 0;
  bool settled = false;
  std::vector<MoveSample> samples;  // for the CSV and the plot
};

/// round(deg · counts_per_rev / 360), ties away from zero (as sim::ReferenceCounts for 4096).
int32_t ReferenceCounts(double target_deg, uint32_t counts_per_rev);

/// Fills nr, nm, error, positioning time and overshoot from `samples` (time-ordered, the
/// record) and the final position `nm` (relative to the start). An empty record gives a
/// positioning time of 0. `band` is the ± counts around Nm (1).
MoveMetrics AnalyzeMove(double target_deg,
                        uint32_t counts_per_rev,
                        std::vector<MoveSample> samples,
                        int32_t nm,
                        int32_t band = 1);

/// Whether a record may end at `now_ms`: no sample in the last `settle_ms` differed from the
/// latest one (and the record is at least that long), and `motion_over` (the caller's
/// knowledge: target reached, or the drive's position demand at the target; a P controller
/// stops outside the position window and never says target reached).
bool RecordSettled(const std::vector<MoveSample>& samples,
                   double now_ms,
                   bool motion_over,
                   double settle_ms);

/// Table 4 figures of one drive's series; compare prints two side by side.
struct ExperimentSummary {
  int moves = 0;
  double max_error_pct = 0.0;
  double mean_error_pct = 0.0;
  int32_t max_abs_error_counts = 0;
  double mean_abs_error_counts = 0.0;
  double max_positioning_time_ms = 0.0;
  double mean_positioning_time_ms = 0.0;
  int32_t max_overshoot_counts = 0;
  double mean_overshoot_counts = 0.0;
  int settled_moves = 0;
};
ExperimentSummary Summarize(const std::vector<MoveMetrics>& moves);

/// Parses "1,5,15,90,360" (degrees, non-zero, finite). Returns empty on a bad list.
std::vector<double> ParseMoveList(const std::string& text);

/// Table 3 as text: a header and one line per move (phi_r, Nr, Nm, error %, positioning time
/// ms, overshoot, settled).
std::string FormatTable(const std::vector<MoveMetrics>& moves);
/// One JSON object for a move (no newline): target_deg, run, nr, nm, error_counts, error_pct,
/// positioning_time_ms, overshoot_counts, settled, samples (count).
std::string MoveJson(const MoveMetrics& m);
/// One JSON object for a summary (no newline).
std::string SummaryJson(const ExperimentSummary& s);
/// compare's side-by-side table of two (or more) nodes' summaries.
std::string FormatComparison(const std::vector<uint8_t>& nodes,
                             const std::vector<ExperimentSummary>& summaries);

}  // namespace tvs::tvsctl
