# robot_agent: one process per robot. The library holds the control core
# (state machine, controllers, safety), the hardware interface and its
# simulator implementation, the partner link and the real-time helpers.
icart_add_library(robot_agent
  SOURCES src/agent.cpp src/config.cpp src/garage.cpp src/loop_margins.cpp src/link.cpp src/rt.cpp src/server_link.cpp src/sim_hardware.cpp
  PUBLIC_DEPS icart::control icart::hw
  PRIVATE_DEPS icart::api icart::layout icart::settings nlohmann_json::nlohmann_json Threads::Threads)
icart_add_executable(icart-agent SOURCES apps/icart_agent.cpp
  DEPS icart::robot_agent icart::hw icart::settings CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
