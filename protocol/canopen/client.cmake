# protocol/canopen/client.cmake: the SDO client (master side of the SDO protocol), used by
# tvsctl and tests. include()d from protocol/CMakeLists.txt after canopen.cmake, so paths are
# relative to protocol/.
add_library(gw_canopen_client STATIC canopen/sdo_client.cpp)
target_link_libraries(gw_canopen_client PUBLIC gw_canopen)
# Cores are exception-free (docs/architecture.md, "Errors are values").
target_compile_options(gw_canopen_client PRIVATE -fno-exceptions)

gw_add_gtest(sdo_client_test
  SOURCES canopen/sdo_client_test.cpp
  LIBS gw_canopen_client)
