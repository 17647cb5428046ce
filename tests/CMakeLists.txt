add_subdirectory(support)
add_subdirectory(fuzz)

gw_add_gtest(od_docs_test
  SOURCES od_docs_test.cpp
  LIBS gw_daemon)
target_compile_definitions(od_docs_test PRIVATE GW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
