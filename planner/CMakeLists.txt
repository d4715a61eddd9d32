# Module 'planner': collision-free, timed plans for robot-pair jobs (docs/planner.md).
# OMPL and FCL are private: no ompl:: or fcl:: type appears in a public header.
#
# OMPL comes in as icart::ompl (cmake/IcartDeps.cmake), as system headers.

icart_add_library(planner
  SOURCES src/world.cpp src/lattice.cpp src/path.cpp src/ompl_rrt.cpp src/reservations.cpp src/planner.cpp
  PUBLIC_DEPS icart::layout
  PRIVATE_DEPS icart::ompl fcl Eigen3::Eigen)

icart_add_executable(icart-plan
  SOURCES apps/icart_plan.cpp
  DEPS icart::planner CLI11::CLI11 nlohmann_json::nlohmann_json)
