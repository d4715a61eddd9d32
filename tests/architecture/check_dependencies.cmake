# Fails when a module includes a module it may not depend on. Run as
#   cmake -DROOT=<source dir> -P check_dependencies.cmake
# The graph below is the one docs/architecture.md draws; it has no cycle.
# A module's own headers and third-party headers are always allowed. The
# programs and harnesses at the top (demo, bench, fuzz, tests) may use any
# module and are not listed.
cmake_minimum_required(VERSION 3.25)
set(allowed_settings "")
set(allowed_layout "")
set(allowed_hw "")
set(allowed_control "settings")                                   # pure: maths, and its settings' reader
set(allowed_planner "layout")                                     # knows only the layout
set(allowed_api "layout")
set(allowed_db "api;layout")
set(allowed_server "api;db;layout;planner")              # never sim, robot_agent or control
set(allowed_sim "control;hw;layout;settings")                     # never planner, server or experiment
set(allowed_robot_agent "control;hw;layout;api;settings")         # never server, sim, experiment, db or planner
set(allowed_experiment "control;hw;sim;robot_agent;settings")
set(allowed_launch "")
set(modules settings layout hw control planner api db server sim robot_agent experiment launch)

set(violations "")
foreach(m IN LISTS modules)
  file(GLOB_RECURSE sources RELATIVE ${ROOT} ${ROOT}/${m}/*.hpp ${ROOT}/${m}/*.cpp ${ROOT}/${m}/*.h)
  if(NOT sources)
    list(APPEND violations "module ${m}: no sources found under ${ROOT}/${m}")
  endif()
  foreach(f IN LISTS sources)
    file(STRINGS ${ROOT}/${f} includes REGEX "^[ \t]*#[ \t]*include[ \t]*[<\"]icart/[a-z_]+/")
    foreach(line IN LISTS includes)
      string(REGEX REPLACE ".*icart/([a-z_]+)/.*" "\\1" dep "${line}")
      if(NOT dep STREQUAL m AND NOT dep IN_LIST allowed_${m})
        list(APPEND violations "${f}: ${m} may not include icart/${dep}/ (allowed: ${m} ${allowed_${m}})")
      endif()
    endforeach()
  endforeach()
endforeach()
if(violations)
  list(JOIN violations "\n" text)
  message(FATAL_ERROR "Forbidden module dependencies:\n${text}")
endif()
message(STATUS "module dependencies: all point the allowed way")
