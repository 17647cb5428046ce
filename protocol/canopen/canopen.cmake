# protocol/canopen/: CiA 301 node core (object dictionary, SDO, NMT, heartbeat, EMCY, SYNC, PDO).
# Plain CMake evaluated in protocol/'s directory scope (include()d from protocol/CMakeLists.txt),
# so paths are relative to protocol/. The node developer appends to the two lists in
# canopen/node.cmake; keep this shape so the two files never collide.
set(GW_CANOPEN_SOURCES
  canopen/od_types.cpp
  canopen/object_dictionary.cpp
  canopen/sdo_codec.cpp
  canopen/sdo_server.cpp)
set(GW_CANOPEN_TESTS
  canopen/od_types_test.cpp
  canopen/object_dictionary_test.cpp
  canopen/sdo_codec_test.cpp
  canopen/sdo_server_test.cpp)

include(canopen/node.cmake OPTIONAL)  # appends to GW_CANOPEN_SOURCES / GW_CANOPEN_TESTS

add_library(gw_canopen STATIC ${GW_CANOPEN_SOURCES})
target_link_libraries(gw_canopen PUBLIC gw_protocol)
# Cores are exception-free (docs/architecture.md, "Errors are values"); the build enforces it.
target_compile_options(gw_canopen PRIVATE -fno-exceptions)

gw_add_gtest(canopen_test
  SOURCES ${GW_CANOPEN_TESTS}
  LIBS gw_canopen)
