# plot/: the SVG line-plot writer that both the simulator (lm629-sim experiment --plot) and the
# tools (tvsctl experiment --plot) draw with, so tools do not reach into sim/ for drawing.
# Standard library only (docs/architecture.md "Folders").
add_library(gw_plot STATIC svg_plot.cpp)
target_compile_options(gw_plot PRIVATE -fno-exceptions)

gw_add_gtest(plot_test
  SOURCES svg_plot_test.cpp
  LIBS gw_plot)
