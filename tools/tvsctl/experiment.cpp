#include "tools/tvsctl/experiment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace tvs::tvsctl {

int32_t ReferenceCounts(double target_deg, uint32_t counts_per_rev) {
  return static_cast<int32_t>(std::lround(target_deg * counts_per_rev / 360.0));
}

MoveMetrics AnalyzeMove(double target_deg,
                        uint32_t counts_per_rev,
                        std::vector<MoveSample> samples,
                        int32_t nm,
                        int32_t band) {
  MoveMetrics m;
  m.target_deg = target_deg;
  m.nr = ReferenceCounts(target_deg, counts_per_rev);
  m.nm = nm;
  m.error_counts = nm - m.nr;
  m.error_pct = m.nr == 0 ? 0.0 : 100.0 * std::abs(m.error_counts) / std::abs(m.nr);
  const int32_t sign = m.nr < 0 ? -1 : 1;
  int32_t overshoot = 0;
  for (const MoveSample& s : samples) {
    overshoot = std::max(overshoot, sign * (s.counts - m.nr));
  }
  m.overshoot_counts = overshoot;
  // Last entry into Nm ± band: the sample after the last one outside it (sim/experiment.cpp).
  size_t entry = 0;
  for (size_t k = samples.size(); k > 0; --k) {
    if (std::abs(samples[k - 1].counts - nm) > band) {
      entry = k;
      break;
    }
  }
  if (entry < samples.size()) {
    m.positioning_time_ms = samples[entry].time_ms;
  } else if (!samples.empty()) {
    m.positioning_time_ms = samples.back().time_ms;
  }
  m.samples = std::move(samples);
  return m;
}

bool RecordSettled(const std::vector<MoveSample>& samples,
                   double now_ms,
                   bool motion_over,
                   double settle_ms) {
  if (!motion_over || samples.empty() || now_ms < settle_ms) {
    return false;
  }
  const int32_t last = samples.back().counts;
  double changed_at = samples.front().time_ms;  // first sample of the final constant run
  for (size_t k = samples.size(); k > 0; --k) {
    if (samples[k - 1].counts != last) {
      changed_at = samples[k].time_ms;
      break;
    }
  }
  return now_ms - changed_at >= settle_ms;
}

ExperimentSummary Summarize(const std::vector<MoveMetrics>& moves) {
  ExperimentSummary s;
  s.moves = static_cast<int>(moves.size());
  if (moves.empty()) {
    return s;
  }
  double err_pct = 0, err = 0, t = 0, over = 0;
  for (const MoveMetrics& m : moves) {
    s.max_error_pct = std::max(s.max_error_pct, m.error_pct);
    s.max_abs_error_counts = std::max(s.max_abs_error_counts, std::abs(m.error_counts));
    s.max_positioning_time_ms = std::max(s.max_positioning_time_ms, m.positioning_time_ms);
    s.max_overshoot_counts = std::max(s.max_overshoot_counts, m.overshoot_counts);
    s.settled_moves += m.settled ? 1 : 0;
    err_pct += m.error_pct;
    err += std::abs(m.error_counts);
    t += m.positioning_time_ms;
    over += m.overshoot_counts;
  }
  const double n = static_cast<double>(moves.size());
  s.mean_error_pct = err_pct / n;
  s.mean_abs_error_counts = err / n;
  s.mean_positioning_time_ms = t / n;
  s.mean_overshoot_counts = over / n;
  return s;
}

std::vector<double> ParseMoveList(const std::string& text) {
  std::vector<double> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    const std::string item = text.substr(pos, comma - pos);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v) || v == 0.0) {
      return {};
    }
    out.push_back(v);
    pos = comma + 1;
  }
  return out;
}

namespace {

std::string Format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

}  // namespace

std::string FormatTable(const std::vector<MoveMetrics>& moves) {
  std::string out = "   phi_r  run       Nr       Nm   error %  t_pos ms  overshoot  settled\n";
  for (const MoveMetrics& m : moves) {
    out += Format("%8g  %3d %8d %8d %9.2f %9.1f %10d  %s\n",
                  m.target_deg,
                  m.run,
                  m.nr,
                  m.nm,
                  m.error_pct,
                  m.positioning_time_ms,
                  m.overshoot_counts,
                  m.settled ? "yes" : "no");
  }
  return out;
}

std::string MoveJson(const MoveMetrics& m) {
  return Format(
      "{\"target_deg\":%g,\"run\":%d,\"nr\":%d,\"nm\":%d,\"error_counts\":%d,\"error_pct\":%.3f,"
      "\"positioning_time_ms\":%.1f,\"overshoot_counts\":%d,\"settled\":%s,\"samples\":%zu}",
      m.target_deg,
      m.run,
      m.nr,
      m.nm,
      m.error_counts,
      m.error_pct,
      m.positioning_time_ms,
      m.overshoot_counts,
      m.settled ? "true" : "false",
      m.samples.size());
}

std::string SummaryJson(const ExperimentSummary& s) {
  return Format(
      "{\"moves\":%d,\"max_error_pct\":%.3f,\"mean_error_pct\":%.3f,\"max_error_counts\":%d,"
      "\"mean_error_counts\":%.3f,\"max_positioning_time_ms\":%.1f,"
      "\"mean_positioning_time_ms\":%.1f,\"max_overshoot_counts\":%d,"
      "\"mean_overshoot_counts\":%.3f,\"settled_moves\":%d}",
      s.moves,
      s.max_error_pct,
      s.mean_error_pct,
      s.max_abs_error_counts,
      s.mean_abs_error_counts,
      s.max_positioning_time_ms,
      s.mean_positioning_time_ms,
      s.max_overshoot_counts,
      s.mean_overshoot_counts,
      s.settled_moves);
}

std::string FormatComparison(const std::vector<uint8_t>& nodes,
                             const std::vector<ExperimentSummary>& summaries) {
  std::string out = Format("%-26s", "");
  for (uint8_t n : nodes) {
    out += Format("%14s", ("node " + std::to_string(n)).c_str());
  }
  out += "\n";
  auto row = [&](const char* name, auto get, const char* fmt) {
    out += Format("%-26s", name);
    for (const ExperimentSummary& s : summaries) {
      out += Format(fmt, get(s));
    }
    out += "\n";
  };
  row(
      "moves", [](const ExperimentSummary& s) { return s.moves; }, "%14d");
  row(
      "max error %", [](const ExperimentSummary& s) { return s.max_error_pct; }, "%14.2f");
  row(
      "mean error %", [](const ExperimentSummary& s) { return s.mean_error_pct; }, "%14.2f");
  row(
      "max error counts",
      [](const ExperimentSummary& s) { return s.max_abs_error_counts; },
      "%14d");
  row(
      "mean error counts",
      [](const ExperimentSummary& s) { return s.mean_abs_error_counts; },
      "%14.2f");
  row(
      "max positioning time ms",
      [](const ExperimentSummary& s) { return s.max_positioning_time_ms; },
      "%14.1f");
  row(
      "mean positioning time ms",
      [](const ExperimentSummary& s) { return s.mean_positioning_time_ms; },
      "%14.1f");
  row(
      "max overshoot counts",
      [](const ExperimentSummary& s) { return s.max_overshoot_counts; },
      "%14d");
  row(
      "mean overshoot counts",
      [](const ExperimentSummary& s) { return s.mean_overshoot_counts; },
      "%14.2f");
  row(
      "settled moves", [](const ExperimentSummary& s) { return s.settled_moves; }, "%14d");
  return out;
}

}  // namespace tvs::tvsctl
