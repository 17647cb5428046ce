# gw_add_gtest(NAME SOURCES a_test.cpp ... LIBS lib ... [LABELS unit|vcan|slow ...])
#
# One GoogleTest binary per module; each test case becomes its own CTest test carrying LABELS
# (default: unit). Labels: `unit` needs no SocketCAN, `vcan` needs vcan0/vcan1 (run through
# tools/vcan-vm), `slow` is long simulation work run in its own CI step.
function(gw_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gmock GTest::gtest_main)
  gtest_discover_tests(${name}
    PROPERTIES LABELS "${ARG_LABELS}"
    DISCOVERY_TIMEOUT 30)
endfunction()
