# One sub-folder per module, mirroring the source tree; e2e/ holds whole-system tests.
foreach(m architecture settings control layout hw sim experiment planner api db server robot_agent e2e browser)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${m}/CMakeLists.txt)
    add_subdirectory(${m})
  endif()
endforeach()
