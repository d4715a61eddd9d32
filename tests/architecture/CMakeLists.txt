# The modules' dependencies point one way (check_dependencies.cmake holds the graph).
add_test(NAME architecture.module_dependencies
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_dependencies.cmake)
set_tests_properties(architecture.module_dependencies PROPERTIES LABELS unit TIMEOUT 60)
