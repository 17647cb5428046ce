# sim/chip.cmake: the byte-level LM629 chip model (owner: chip). Included from
# sim/CMakeLists.txt. Pure C++ (no OS headers): trajectory generator, PID filter and the
# host-port state machine, stepped by the caller (time passed in, never read).
add_library(gw_sim_chip STATIC
  lm629_chip.cpp
  lm629_filter.cpp
  lm629_trajectory.cpp)
# lm629/port.h (the seam the chip implements) and lm629/commands.h (codes, bits, layouts).
target_link_libraries(gw_sim_chip PUBLIC gw_lm629)
target_compile_options(gw_sim_chip PRIVATE -fno-exceptions)

gw_add_gtest(sim_chip_test
  SOURCES lm629_chip_test.cpp
          lm629_chip_driver_test.cpp
          lm629_filter_test.cpp
          lm629_trajectory_test.cpp
  LIBS gw_sim_chip)
