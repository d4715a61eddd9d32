icart_add_gtest(test_planner
  SOURCES world_test.cpp planner_test.cpp reservations_test.cpp cli_test.cpp timing_test.cpp sweep_test.cpp
  DEPS icart::planner icart::layout fcl Eigen3::Eigen
  LABELS planner
  TIMEOUT 120)
# Its sources each define helpers (demo(), load(), sweep()) in an anonymous
# namespace: compiled one by one, not as a unity batch.
set_target_properties(test_planner PROPERTIES UNITY_BUILD OFF)
# world_test checks the internal fast and FCL worlds directly.
target_include_directories(test_planner PRIVATE ${CMAKE_SOURCE_DIR}/planner/src)
# cli_test runs the real icart-plan.
add_dependencies(test_planner icart-plan)
