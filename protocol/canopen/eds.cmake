# protocol/canopen/: EDS generator, EDS linter and OD reference generator (gw_canopen_eds /
# eds_test). Included from protocol/CMakeLists.txt right after canopen/canopen.cmake, so paths
# are relative to protocol/. Guarded: configure must not break while gw_canopen is absent.
if(TARGET gw_canopen)
  add_library(gw_canopen_eds STATIC
    canopen/eds.cpp
    canopen/eds_lint.cpp
    canopen/od_markdown.cpp)
  target_link_libraries(gw_canopen_eds PUBLIC gw_canopen)
  # Cores are exception-free (docs/architecture.md, "Errors are values").
  target_compile_options(gw_canopen_eds PRIVATE -fno-exceptions)

  gw_add_gtest(eds_test
    SOURCES canopen/eds_test.cpp canopen/eds_lint_test.cpp canopen/od_markdown_test.cpp
    LIBS gw_canopen_eds)
endif()
