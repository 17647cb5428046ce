# sim/: the chain below the serial line in software (docs/architecture.md). Two owners, two files:
# plant.cmake (H-bridge, DC motor, friction, encoder: target gw_sim_plant) and
# chip.cmake (byte-level LM629 model: target gw_sim_chip). Tools built from both
# (lm629-sim, sim-bench) are declared in tools.cmake.
include(plant.cmake OPTIONAL)
include(chip.cmake OPTIONAL)
include(tools.cmake OPTIONAL)
include(link.cmake OPTIONAL)  # simulated Arduino + pty mode (gw_sim_arduino, gw_sim_pty)

# The simulated axis serves real-time tests (tvs-gatewayd --backend sim, lm629-sim's pty) in
# every build, including Debug under qemu TCG, where Eigen's unoptimised templates made one
# simulated millisecond cost up to 1.7 ms of wall time. So the models are always optimised;
# they keep -g, and the code that calls them (gateway, tests) stays -O0 in Debug.
foreach(gw_sim_lib gw_sim_plant gw_sim_chip gw_sim_axis gw_sim_arduino)
  if(TARGET ${gw_sim_lib})
    target_compile_options(${gw_sim_lib} PRIVATE $<$<CONFIG:Debug>:-O2>)
  endif()
endforeach()
