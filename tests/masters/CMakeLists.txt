# Master-conformance suite (docs/masters.md): how the masters users run (lely + ros2_canopen,
# python canopen BaseNode402, the EPOS command library) drive tvs-gatewayd --backend sim on
# vcan0, frame by frame with each master's own timing rules. Label `vcan`: run through
# tools/vcan-vm.
add_library(gw_master_harness STATIC can_master.cpp master_fixture.cpp)
target_link_libraries(gw_master_harness PUBLIC gw_test_support gw_sys gw_tvsctl_core GTest::gtest)
target_compile_definitions(gw_master_harness PRIVATE
  GW_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

foreach(_gw_master lely_ros2_canopen python_canopen epos_library)
  gw_add_gtest(${_gw_master}_vcan_test
    SOURCES ${_gw_master}_test.cpp
    LIBS gw_master_harness
    LABELS vcan)
  add_dependencies(${_gw_master}_vcan_test tvs-gatewayd)
endforeach()
