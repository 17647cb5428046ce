# sim/: the chain below the serial line in software (DESIGN.md). Two owners, two files:
# plant.cmake (H-bridge, DC motor, friction, encoder: target gw_sim_plant) and
# chip.cmake (byte-level LM629 model: target gw_sim_chip). Tools built from both
# (lm629-sim, sim-bench) are declared in tools.cmake.
include(plant.cmake OPTIONAL)
include(chip.cmake OPTIONAL)
include(tools.cmake OPTIONAL)
include(link.cmake OPTIONAL)  # simulated Arduino + pty mode (gw_sim_arduino, gw_sim_pty)
