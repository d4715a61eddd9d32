# Benchmarks print their figures; they are never run as tests.
foreach(m control planner api sim garage transport margins)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${m}/CMakeLists.txt)
    add_subdirectory(${m})
  endif()
endforeach()
