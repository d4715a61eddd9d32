# Module 'planner': collision-free, timed plans for robot-pair jobs (docs/planner.md).
# OMPL and FCL are private: no ompl:: or fcl:: type appears in a public header.
#
# OMPL: Debian's omplConfig.cmake appends libboost_serialization.so, libboost_filesystem.so
# and libboost_system.so to OMPL_LIBRARIES, whose unversioned symlinks exist only with the
# -dev packages (not installed here), so linking icart::ompl fails. libompl.so records its
# own Boost dependencies, so link just the library found by find_library (the cache entry).
add_library(icart_planner_ompl INTERFACE)
target_include_directories(icart_planner_ompl SYSTEM INTERFACE ${OMPL_INCLUDE_DIRS})
target_link_libraries(icart_planner_ompl INTERFACE $CACHE{OMPL_LIBRARIES})

icart_add_library(planner
  SOURCES src/world.cpp src/lattice.cpp src/path.cpp src/ompl_rrt.cpp src/reservations.cpp src/planner.cpp
  PUBLIC_DEPS icart::layout
  PRIVATE_DEPS icart_planner_ompl fcl Eigen3::Eigen)

icart_add_executable(icart-plan
  SOURCES apps/icart_plan.cpp
  DEPS icart::planner CLI11::CLI11 nlohmann_json::nlohmann_json)
