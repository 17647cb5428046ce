# lm629/: LM629 command set, units and host-side driver over an abstract port
# (docs/architecture.md, "Folders, and what each may depend on"). Depends on protocol/ only;
# exception-free (docs/architecture.md, "Errors are values").
add_library(gw_lm629 STATIC
  bus_ops.cpp
  commands.cpp
  driver.cpp
  error.cpp
  operations.cpp
  units.cpp)
target_link_libraries(gw_lm629 PUBLIC gw_protocol)
target_compile_options(gw_lm629 PRIVATE -fno-exceptions)

# Test support: ScriptedLm629Port (links GoogleTest; never linked into production code).
add_library(gw_lm629_testing STATIC
  scripted_port.cpp)
target_link_libraries(gw_lm629_testing PUBLIC gw_lm629 GTest::gtest)

gw_add_gtest(lm629_test
  SOURCES
    commands_test.cpp
    driver_test.cpp
    operations_test.cpp
    scripted_port_test.cpp
    units_test.cpp
  LIBS gw_lm629 gw_lm629_testing)
