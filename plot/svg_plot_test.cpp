#include "plot/svg_plot.h"

#include <gtest/gtest.h>

namespace tvs::plot {
namespace {

TEST(SvgPlot, NiceTicks_OneTwoFiveSteps) {
  EXPECT_EQ(NiceTicks(0.0, 10.0, 5), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(NiceTicks(0.0, 1.0, 4), (std::vector<double>{0, 0.5, 1.0}));
  EXPECT_EQ(NiceTicks(-30.0, 70.0, 5), (std::vector<double>{-20, 0, 20, 40, 60}));
  EXPECT_EQ(NiceTicks(3.0, 3.0, 5), (std::vector<double>{3.0}));
}

TEST(SvgPlot, RenderSvg_TinyPlot_GoldenText) {
  PlotSpec spec;
  spec.title = "T<1>";
  spec.x_label = "t [ms]";
  spec.y_label = "pos";
  spec.width_px = 330;
  spec.height_px = 195;
  spec.series.push_back({"a", {0.0, 1.0}, {0.0, 2.0}});
  spec.series.push_back({"b&c", {0.0, 1.0}, {2.0, 1.0}});
  spec.series.push_back({"empty", {}, {}});
  // Checked by hand: the plot area is 100 × 100 px at (70, 40); x 0..1 → 70..170 px,
  // y 0..2 → 140..40 px, so (0, 0) → 70,140 and (1, 2) → 170,40.
  const char* golden =
      R"svg(<svg xmlns="http://www.w3.org/2000/svg" width="330" height="195" viewBox="0 0 330 195" font-family="sans-serif" font-size="12">
<rect width="100%" height="100%" fill="white"/>
<text x="120.00" y="25.00" text-anchor="middle" font-size="14">T&lt;1&gt;</text>
<line x1="70.00" y1="40.00" x2="70.00" y2="140.00" stroke="#dddddd"/>
<text x="70.00" y="156.00" text-anchor="middle">0</text>
<line x1="90.00" y1="40.00" x2="90.00" y2="140.00" stroke="#dddddd"/>
<text x="90.00" y="156.00" text-anchor="middle">0.2</text>
<line x1="110.00" y1="40.00" x2="110.00" y2="140.00" stroke="#dddddd"/>
<text x="110.00" y="156.00" text-anchor="middle">0.4</text>
<line x1="130.00" y1="40.00" x2="130.00" y2="140.00" stroke="#dddddd"/>
<text x="130.00" y="156.00" text-anchor="middle">0.6</text>
<line x1="150.00" y1="40.00" x2="150.00" y2="140.00" stroke="#dddddd"/>
<text x="150.00" y="156.00" text-anchor="middle">0.8</text>
<line x1="170.00" y1="40.00" x2="170.00" y2="140.00" stroke="#dddddd"/>
<text x="170.00" y="156.00" text-anchor="middle">1</text>
<line x1="70.00" y1="140.00" x2="170.00" y2="140.00" stroke="#dddddd"/>
<text x="64.00" y="144.00" text-anchor="end">0</text>
<line x1="70.00" y1="115.00" x2="170.00" y2="115.00" stroke="#dddddd"/>
<text x="64.00" y="119.00" text-anchor="end">0.5</text>
<line x1="70.00" y1="90.00" x2="170.00" y2="90.00" stroke="#dddddd"/>
<text x="64.00" y="94.00" text-anchor="end">1</text>
<line x1="70.00" y1="65.00" x2="170.00" y2="65.00" stroke="#dddddd"/>
<text x="64.00" y="69.00" text-anchor="end">1.5</text>
<line x1="70.00" y1="40.00" x2="170.00" y2="40.00" stroke="#dddddd"/>
<text x="64.00" y="44.00" text-anchor="end">2</text>
<rect x="70.00" y="40.00" width="100.00" height="100.00" fill="none" stroke="black"/>
<text x="120.00" y="180.00" text-anchor="middle">t [ms]</text>
<text x="18" y="90.00" text-anchor="middle" transform="rotate(-90 18 90.00)">pos</text>
<polyline fill="none" stroke="#1f77b4" stroke-width="1.5" points="70.00,140.00 170.00,40.00"/>
<line x1="182.00" y1="50.00" x2="206.00" y2="50.00" stroke="#1f77b4" stroke-width="2"/>
<text x="212.00" y="54.00">a</text>
<polyline fill="none" stroke="#d62728" stroke-width="1.5" points="70.00,40.00 170.00,90.00"/>
<line x1="182.00" y1="68.00" x2="206.00" y2="68.00" stroke="#d62728" stroke-width="2"/>
<text x="212.00" y="72.00">b&amp;c</text>
</svg>
)svg";
  EXPECT_EQ(RenderSvg(spec), golden);
}

}  // namespace
}  // namespace tvs::plot
