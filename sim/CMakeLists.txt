# sim: simulated hardware. The rig library (physics of the carried assembly,
# caster-driven bases, couplings and sensors) is shared by the in-process
# experiment and the garage simulator.
icart_add_library(sim_rig
  SOURCES src/rig.cpp
  PUBLIC_DEPS icart::control)
