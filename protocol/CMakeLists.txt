# protocol/: the C++ standard library only (no OS headers; checked by tools/check-includes).
add_library(gw_protocol STATIC
  can_frame.cpp
  check.cpp
  canopen/sdo_abort.cpp)
target_compile_options(gw_protocol PRIVATE -fno-exceptions)

gw_add_gtest(protocol_test
  SOURCES can_frame_test.cpp
  LIBS gw_protocol)

# Sub-modules own their CMake files: protocol/canopen/canopen.cmake (CiA 301 node core)
# and protocol/link/CMakeLists.txt (serial link codec, shared with firmware).
include(canopen/canopen.cmake OPTIONAL)
include(canopen/eds.cmake OPTIONAL)  # EDS + OD reference generators (gw_canopen_eds)
include(canopen/client.cmake OPTIONAL)  # SDO client (gw_canopen_client)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/link/CMakeLists.txt)
  add_subdirectory(link)
endif()
