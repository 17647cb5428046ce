# The daemon's side of the serial link (docs/link-protocol.md "The daemon's link client"):
#   link_client.*  pure protocol core (no I/O): handshake, pipelined retried requests,
#                  telemetry cache, statistics
#   serial_link.*  the I/O shell: PosixSerialPort + EventLoop, reopen every 500 ms
add_library(gw_link_client STATIC
  ${CMAKE_CURRENT_LIST_DIR}/link_client.cpp
  ${CMAKE_CURRENT_LIST_DIR}/serial_link.cpp)
target_link_libraries(gw_link_client PUBLIC gw_link gw_sys gw_lm629)

# Unit tests run the REAL firmware link handler (firmware/core) as the peer, over its fake HAL:
# in memory (link_client_test.cpp) and through a pty (serial_link_test.cpp, label unit: a pty
# needs no CAN).
gw_add_gtest(link_client_test
  SOURCES
    ${CMAKE_CURRENT_LIST_DIR}/link_client_test.cpp
    ${CMAKE_CURRENT_LIST_DIR}/serial_link_test.cpp
    ${PROJECT_SOURCE_DIR}/firmware/core/fake_hal.cpp
  LIBS gw_link_client gw_firmware_core util)
target_link_libraries(link_client_test PRIVATE gw_test_support)
# End to end through lm629-sim's pty mode, when the simulator is part of this build.
if(TARGET lm629-sim)
  add_dependencies(link_client_test lm629-sim)
  target_compile_definitions(link_client_test PRIVATE
    GW_LM629_SIM_PTY="$<TARGET_FILE:lm629-sim>")
endif()

# Benchmark: round-trip latency and telemetry rate through lm629-sim (docs/benchmarks.md).
add_executable(link-bench ${PROJECT_SOURCE_DIR}/tools/link_bench.cpp)
target_link_libraries(link-bench PRIVATE gw_link_client gw_sim_pty)
if(TARGET lm629-sim)
  add_dependencies(link-bench lm629-sim)
endif()
