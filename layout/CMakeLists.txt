# Module 'layout': the garage layout format (docs/garage-format.md), plane geometry and
# the trajectory value type shared by planner, server, simulator and robot agents.
icart_add_library(layout
  SOURCES src/car_mass.cpp src/geometry.cpp src/json_lines.cpp src/layout.cpp src/validate.cpp src/trajectory.cpp
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
