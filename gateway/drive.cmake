# gateway/drive.cmake (owner: drive; included from gateway/CMakeLists.txt): the CiA 402 drive.
# gw_drive: the axis seam (drive/axis.h), the in-process simulated backend, the CiA 402 power
# state machine and the Drive (OD rows, modes, faults). No file descriptors, no clocks: time
# is passed in, so it is exception-free like the other cores.
add_library(gw_drive STATIC
  drive/axis.cpp
  drive/sim_axis_backend.cpp
  drive/cia402.cpp
  drive/drive.cpp)
target_link_libraries(gw_drive PUBLIC gw_canopen gw_lm629 gw_sim_axis)
target_compile_options(gw_drive PRIVATE -fno-exceptions)

gw_add_gtest(drive_test
  SOURCES
    drive/cia402_test.cpp
    drive/sim_axis_backend_test.cpp
    drive/drive_test.cpp
  LIBS gw_drive gw_canopen_eds)
