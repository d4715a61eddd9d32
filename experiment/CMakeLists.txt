# experiment: the paper's experiment in one process (controllers + rig).
icart_add_library(experiment
  SOURCES src/config.cpp src/experiment.cpp src/output.cpp
  PUBLIC_DEPS icart::control icart::sim_rig icart::robot_agent icart::settings
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# --processes starts icart-sim and two icart-agent (apps/processes.cpp).
icart_add_executable(icart-experiment SOURCES apps/icart_experiment.cpp apps/processes.cpp
  DEPS icart::experiment icart::sim CLI11::CLI11 nlohmann_json::nlohmann_json)
add_dependencies(icart-experiment icart-sim icart-agent)
