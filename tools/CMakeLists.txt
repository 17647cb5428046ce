# tools/: command-line tools and benchmarks. Each tool is one target into build*/bin/.
add_executable(can-storm-bench can_storm_bench.cpp)
target_link_libraries(can-storm-bench PRIVATE gw_sys gw_test_support)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tvsctl/CMakeLists.txt)
  add_subdirectory(tvsctl)
endif()
