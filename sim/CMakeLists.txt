# sim: simulated hardware. The rig library (physics of the carried assembly,
# caster-driven bases, couplings and sensors) is shared by the in-process
# experiment and the garage simulator.
icart_add_library(sim_rig
  SOURCES src/rig.cpp src/rig_config.cpp
  PUBLIC_DEPS icart::control
  PRIVATE_DEPS icart::settings nlohmann_json::nlohmann_json)
# The simulator process's engine: the rig served over TCP, lockstep or real time.
icart_add_library(sim
  SOURCES src/rig_server.cpp src/process.cpp src/rig_launch.cpp src/garage_world.cpp src/garage_server.cpp
  PUBLIC_DEPS icart::sim_rig icart::hw icart::layout
  PRIVATE_DEPS nlohmann_json::nlohmann_json fcl Eigen3::Eigen)
icart_add_executable(icart-sim SOURCES apps/icart_sim.cpp
  DEPS icart::sim icart::settings CLI11::CLI11)
