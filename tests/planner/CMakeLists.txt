icart_add_gtest(test_planner
  SOURCES world_test.cpp planner_test.cpp reservations_test.cpp cli_test.cpp timing_test.cpp sweep_test.cpp
  DEPS icart::planner icart::layout fcl Eigen3::Eigen
  LABELS planner
  TIMEOUT 120)
# world_test checks the internal fast and FCL worlds directly.
target_include_directories(test_planner PRIVATE ${CMAKE_SOURCE_DIR}/planner/src)
# cli_test runs the real icart-plan.
add_dependencies(test_planner icart-plan)
