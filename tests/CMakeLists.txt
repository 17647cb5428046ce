add_subdirectory(support)
add_subdirectory(fuzz)

gw_add_gtest(od_docs_test
  SOURCES od_docs_test.cpp
  LIBS gw_daemon)
target_compile_definitions(od_docs_test PRIVATE GW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# tvs-gatewayd on real vcan, driven with can-utils.
gw_add_gtest(gatewayd_vcan_test
  SOURCES vcan/gatewayd_cia301_test.cpp
  LIBS gw_test_support
  LABELS vcan)
target_compile_definitions(gatewayd_vcan_test PRIVATE
  GW_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}" GW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(gatewayd_vcan_test tvs-gatewayd)

# tvs-gatewayd --backend sim as a CiA 402 drive on real vcan.
gw_add_gtest(gatewayd_cia402_vcan_test
  SOURCES vcan/gatewayd_cia402_test.cpp
  LIBS gw_test_support
  LABELS vcan)
target_compile_definitions(gatewayd_cia402_vcan_test PRIVATE
  GW_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(gatewayd_cia402_vcan_test tvs-gatewayd)
