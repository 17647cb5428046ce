# Header self-containment (docs/architecture.md, "Conventions in the code"): one generated
# translation unit per public header, each including only that header, compiled as part of the
# default build. A header that forgets an include it needs fails here instead of in some later
# user.
# firmware/avr/ is AVR-only and left out.
file(GLOB_RECURSE gw_public_headers CONFIGURE_DEPENDS
  RELATIVE ${PROJECT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/protocol/*.h ${PROJECT_SOURCE_DIR}/lm629/*.h ${PROJECT_SOURCE_DIR}/plot/*.h
  ${PROJECT_SOURCE_DIR}/sim/*.h ${PROJECT_SOURCE_DIR}/gateway/*.h
  ${PROJECT_SOURCE_DIR}/firmware/core/*.h ${PROJECT_SOURCE_DIR}/tests/support/*.h)
set(gw_header_tus "")
foreach(header IN LISTS gw_public_headers)
  string(MAKE_C_IDENTIFIER "${header}" tu_name)
  set(tu ${CMAKE_BINARY_DIR}/header_check/${tu_name}.cpp)
  set(content "#include \"${header}\"  // must compile on its own\n")
  if(EXISTS ${tu})
    file(READ ${tu} old)
  else()
    set(old "")
  endif()
  if(NOT old STREQUAL content)
    file(WRITE ${tu} "${content}")
  endif()
  list(APPEND gw_header_tus ${tu})
endforeach()
if(gw_header_tus)
  add_library(gw_header_check OBJECT ${gw_header_tus})
  find_package(Eigen3 QUIET)
  if(TARGET Eigen3::Eigen)
    target_link_libraries(gw_header_check PRIVATE Eigen3::Eigen)
  endif()
  find_package(fmt REQUIRED)
  target_link_libraries(gw_header_check PRIVATE GTest::gmock fmt::fmt)
endif()
