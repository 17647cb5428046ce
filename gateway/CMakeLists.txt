# gateway/: the only module that touches file descriptors, clocks and Linux headers.
add_library(gw_sys STATIC
  sys_error.cpp
  can_tx_queue.cpp
  socketcan_bus.cpp)
target_link_libraries(gw_sys PUBLIC gw_protocol)

gw_add_gtest(gateway_test
  SOURCES can_tx_queue_test.cpp
  LIBS gw_sys)

gw_add_gtest(socketcan_bus_test
  SOURCES socketcan_bus_test.cpp
  LIBS gw_sys gw_test_support
  LABELS vcan)
