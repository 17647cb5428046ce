# protocol/canopen/: the node developer's part of gw_canopen / canopen_test (included by
# canopen.cmake; paths relative to protocol/).
list(APPEND GW_CANOPEN_SOURCES
  canopen/nmt.cpp
  canopen/heartbeat.cpp
  canopen/emcy.cpp
  canopen/sync.cpp
  canopen/pdo.cpp
  canopen/store.cpp
  canopen/node.cpp)
list(APPEND GW_CANOPEN_TESTS
  canopen/nmt_test.cpp
  canopen/heartbeat_test.cpp
  canopen/emcy_test.cpp
  canopen/sync_test.cpp
  canopen/pdo_test.cpp
  canopen/store_test.cpp
  canopen/node_test.cpp)
