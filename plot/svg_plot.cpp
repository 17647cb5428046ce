#include "plot/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace tvs::plot {

namespace {

// Margins (px) around the plot area: room for tick labels, axis titles and the title.
constexpr double kLeft = 70.0;
constexpr double kRight = 160.0;  // legend column
constexpr double kTop = 40.0;
constexpr double kBottom = 55.0;

constexpr const char* kPalette[] = {
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};

std::string Num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2f", v);
  return buffer;
}

std::string TickLabel(double v) {
  if (std::abs(v) < 1e-12) {
    v = 0.0;  // no "-0"
  }
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", v);
  return buffer;
}

std::string Escape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

std::vector<double> NiceTicks(double lo, double hi, int target_count) {
  if (!(hi > lo) || target_count < 1) {
    return {lo};
  }
  const double raw = (hi - lo) / target_count;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double fraction = raw / magnitude;
  const double step = (fraction <= 1.0   ? 1.0
                       : fraction <= 2.0 ? 2.0
                       : fraction <= 5.0 ? 5.0
                                         : 10.0) *
                      magnitude;
  std::vector<double> ticks;
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double t = first; t <= hi + step * 1e-9; t += step) {
    ticks.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  }
  return ticks;
}

std::string RenderSvg(const PlotSpec& spec) {
  double x_lo = std::numeric_limits<double>::infinity();
  double x_hi = -x_lo;
  double y_lo = x_lo;
  double y_hi = -x_lo;
  for (const PlotSeries& s : spec.series) {
    for (size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) {
      x_lo = std::min(x_lo, s.x[k]);
      x_hi = std::max(x_hi, s.x[k]);
      y_lo = std::min(y_lo, s.y[k]);
      y_hi = std::max(y_hi, s.y[k]);
    }
  }
  if (!(x_hi >= x_lo)) {
    x_lo = 0.0;
    x_hi = 1.0;
    y_lo = 0.0;
    y_hi = 1.0;
  }
  if (x_hi == x_lo) {
    x_hi = x_lo + 1.0;
  }
  if (y_hi == y_lo) {
    y_hi = y_lo + 1.0;
  }
  // Extend the ranges to whole ticks so the curves never touch the frame between ticks.
  const std::vector<double> x_ticks0 = NiceTicks(x_lo, x_hi, 8);
  const std::vector<double> y_ticks0 = NiceTicks(y_lo, y_hi, 6);
  const double x_step = x_ticks0.size() > 1 ? x_ticks0[1] - x_ticks0[0] : 1.0;
  const double y_step = y_ticks0.size() > 1 ? y_ticks0[1] - y_ticks0[0] : 1.0;
  x_lo = std::floor(x_lo / x_step + 1e-9) * x_step;
  x_hi = std::ceil(x_hi / x_step - 1e-9) * x_step;
  y_lo = std::floor(y_lo / y_step + 1e-9) * y_step;
  y_hi = std::ceil(y_hi / y_step - 1e-9) * y_step;
  const std::vector<double> x_ticks = NiceTicks(x_lo, x_hi, 8);
  const std::vector<double> y_ticks = NiceTicks(y_lo, y_hi, 6);

  const double w = spec.width_px;
  const double h = spec.height_px;
  const double plot_w = w - kLeft - kRight;
  const double plot_h = h - kTop - kBottom;
  auto px = [&](double x) { return kLeft + (x - x_lo) / (x_hi - x_lo) * plot_w; };
  auto py = [&](double y) { return kTop + (y_hi - y) / (y_hi - y_lo) * plot_h; };

  std::string out;
  out += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(spec.width_px) +
         "\" height=\"" + std::to_string(spec.height_px) + "\" viewBox=\"0 0 " +
         std::to_string(spec.width_px) + " " + std::to_string(spec.height_px) +
         "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  out += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  out += "<text x=\"" + Num(kLeft + plot_w / 2) + "\" y=\"" + Num(kTop / 2 + 5) +
         "\" text-anchor=\"middle\" font-size=\"14\">" + Escape(spec.title) + "</text>\n";
  // Grid and ticks.
  for (const double t : x_ticks) {
    const std::string x = Num(px(t));
    out += "<line x1=\"" + x + "\" y1=\"" + Num(kTop) + "\" x2=\"" + x + "\" y2=\"" +
           Num(kTop + plot_h) + "\" stroke=\"#dddddd\"/>\n";
    out += "<text x=\"" + x + "\" y=\"" + Num(kTop + plot_h + 16) + "\" text-anchor=\"middle\">" +
           TickLabel(t) + "</text>\n";
  }
  for (const double t : y_ticks) {
    const std::string y = Num(py(t));
    out += "<line x1=\"" + Num(kLeft) + "\" y1=\"" + y + "\" x2=\"" + Num(kLeft + plot_w) +
           "\" y2=\"" + y + "\" stroke=\"#dddddd\"/>\n";
    out += "<text x=\"" + Num(kLeft - 6) + "\" y=\"" + Num(py(t) + 4) + "\" text-anchor=\"end\">" +
           TickLabel(t) + "</text>\n";
  }
  // Frame (the axes).
  out += "<rect x=\"" + Num(kLeft) + "\" y=\"" + Num(kTop) + "\" width=\"" + Num(plot_w) +
         "\" height=\"" + Num(plot_h) + "\" fill=\"none\" stroke=\"black\"/>\n";
  out += "<text x=\"" + Num(kLeft + plot_w / 2) + "\" y=\"" + Num(h - 15) +
         "\" text-anchor=\"middle\">" + Escape(spec.x_label) + "</text>\n";
  out += "<text x=\"18\" y=\"" + Num(kTop + plot_h / 2) +
         "\" text-anchor=\"middle\" transform=\"rotate(-90 18 " + Num(kTop + plot_h / 2) + ")\">" +
         Escape(spec.y_label) + "</text>\n";
  // Series and legend.
  int index = 0;
  for (const PlotSeries& s : spec.series) {
    const size_t n = std::min(s.x.size(), s.y.size());
    if (n == 0) {
      continue;
    }
    const char* colour = kPalette[index % 8];
    out += "<polyline fill=\"none\" stroke=\"" + std::string(colour) +
           "\" stroke-width=\"1.5\" points=\"";
    for (size_t k = 0; k < n; ++k) {
      if (k > 0) {
        out += ' ';
      }
      out += Num(px(s.x[k])) + "," + Num(py(s.y[k]));
    }
    out += "\"/>\n";
    const double ly = kTop + 10 + 18 * index;
    const double lx = kLeft + plot_w + 12;
    out += "<line x1=\"" + Num(lx) + "\" y1=\"" + Num(ly) + "\" x2=\"" + Num(lx + 24) + "\" y2=\"" +
           Num(ly) + "\" stroke=\"" + colour + "\" stroke-width=\"2\"/>\n";
    out += "<text x=\"" + Num(lx + 30) + "\" y=\"" + Num(ly + 4) + "\">" + Escape(s.label) +
           "</text>\n";
    ++index;
  }
  out += "</svg>\n";
  return out;
}

}  // namespace tvs::plot
