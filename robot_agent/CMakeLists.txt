# Module 'robot_agent': see docs/architecture.md. Target icart::robot_agent is defined here once
# the module has sources (icart_add_library(robot_agent SOURCES ...)).
