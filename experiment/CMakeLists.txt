# experiment: the paper's experiment in one process (controllers + rig).
icart_add_library(experiment
  SOURCES src/config.cpp src/experiment.cpp src/output.cpp
  PUBLIC_DEPS icart::control icart::sim_rig
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
icart_add_executable(icart-experiment SOURCES apps/icart_experiment.cpp DEPS icart::experiment CLI11::CLI11)
