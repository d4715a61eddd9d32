# icart-margins: the pair's linearised loop and its margins (docs/control.md).
icart_add_executable(icart-margins SOURCES icart_margins.cpp
  DEPS icart::control icart::layout icart::robot_agent icart::sim CLI11::CLI11 nlohmann_json::nlohmann_json)
