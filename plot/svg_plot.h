// A small hand-written SVG line-plot writer for the figures of lm629-sim and tvsctl (position
// against time, like the paper's Fig. 6): axes, "nice" ticks with labels, axis titles, one polyline
// per series, a legend. No dependencies; the output is deterministic text (golden-tested).
#pragma once

#include <string>
#include <vector>

namespace tvs::plot {

struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;  // same length as x
};

struct PlotSpec {
  std::string title;
  std::string x_label;
  std::string y_label;
  int width_px = 800;
  int height_px = 500;
  std::vector<PlotSeries> series;
};

/// Tick positions covering [lo, hi] with a 1-2-5 step, about `target_count` of them.
/// Returns {lo} if hi <= lo.
std::vector<double> NiceTicks(double lo, double hi, int target_count);

/// The SVG document for `spec`. Empty series are skipped; with no data at all the axes span
/// [0, 1]. Colours cycle through a fixed 8-colour palette. Numbers are printed with %g-style
/// formatting at 2 decimals for coordinates, so the text is stable across runs.
std::string RenderSvg(const PlotSpec& spec);

}  // namespace tvs::plot
