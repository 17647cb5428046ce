# sim/plant.cmake (included from sim/CMakeLists.txt): the simulated axis below the LM629 —
# H-bridge, DC motor, friction, encoder — and its TOML parameters (docs/simulator.md).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

add_library(gw_sim_plant STATIC
  dc_motor.cpp
  encoder.cpp
  friction.cpp
  h_bridge.cpp
  plant.cpp
  plant_params.cpp)
# Eigen is in the public headers (DcMotor::State). toml++ is used header-only inside
# plant_params.cpp (exceptions off there), so only its headers are needed.
target_link_libraries(gw_sim_plant PUBLIC Eigen3::Eigen gw_protocol)

gw_add_gtest(sim_plant_test
  SOURCES
    dc_motor_test.cpp
    encoder_test.cpp
    friction_test.cpp
    h_bridge_test.cpp
    plant_params_test.cpp
    plant_reference.cpp
    plant_test.cpp
  LIBS gw_sim_plant)
target_compile_definitions(sim_plant_test PRIVATE
  GW_SIM_DEFAULT_PARAMS_TOML="${CMAKE_CURRENT_SOURCE_DIR}/dcx22l.toml")

# The slip path against a 256-sub-step reference on the LM629's hunting workload: needs the
# chip and driver (gw_sim_axis, defined in tools.cmake; CMake resolves the name at generate).
gw_add_gtest(sim_plant_hunting_test
  SOURCES
    plant_hunting_test.cpp
    plant_reference.cpp
  LIBS gw_sim_axis)
