# Helpers that give every target of ours the same warnings and options.

# Strict warnings on our own code only; third-party headers come in through
# imported targets and are treated as system headers.
function(icart_target_options tgt)
  target_compile_options(${tgt} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  # GCC 12 reports -Wrestrict false positives inside libstdc++'s
  # std::string concatenation at -O2/-O3 (GCC bug 105329); keep it a warning.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${tgt} PRIVATE -Wno-error=restrict)
  endif()
  if(ICART_WERROR)
    target_compile_options(${tgt} PRIVATE -Werror)
  endif()
  # In a unity build GCC sees a source's anonymous namespace as a header's
  # and warns of every Impl member whose type is declared in one.
  if(CMAKE_UNITY_BUILD AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${tgt} PRIVATE -Wno-subobject-linkage)
  endif()
  if(ICART_SANITIZE)
    target_compile_options(${tgt} PRIVATE -fsanitize=${ICART_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_link_options(${tgt} PRIVATE -fsanitize=${ICART_SANITIZE})
    # Targets under a folder listed in ICART_SANITIZE_O0 (e.g. server;tests/api)
    # are compiled at -O0 in a sanitized build, whatever the build type's level
    # (scripts/sanitize.sh: the template-heavy network code, half the compile
    # time and not what the tests' run time goes on).
    file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
    foreach(dir IN LISTS ICART_SANITIZE_O0)
      if(rel STREQUAL dir OR rel MATCHES "^${dir}/")
        target_compile_options(${tgt} PRIVATE -O0)
      endif()
    endforeach()
  endif()
endfunction()

# icart_add_library(<name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Creates target icart_<name> with alias icart::<name>; public headers live in
# <module>/include/icart/<name>/.
function(icart_add_library name)
  cmake_parse_arguments(A "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(icart_${name} STATIC ${A_SOURCES})
  add_library(icart::${name} ALIAS icart_${name})
  target_include_directories(icart_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(icart_${name} PUBLIC ${A_PUBLIC_DEPS} PRIVATE ${A_PRIVATE_DEPS})
  set_target_properties(icart_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  icart_target_options(icart_${name})
endfunction()

# icart_add_executable(<name> SOURCES ... DEPS ...): a program in <build>/bin/.
# Every program is also part of the build target icart-programs (all of
# them, benchmarks included, without the tests): scripts/test.sh builds it
# with the test sets it runs in this build.
function(icart_add_executable name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS})
  icart_target_options(${name})
  if(NOT TARGET icart-programs)
    add_custom_target(icart-programs)
  endif()
  add_dependencies(icart-programs ${name})
endfunction()

# icart_add_gtest(<name> SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s] [RESOURCE_LOCK r]
#                 [FLAKY test ...]): FLAKY names test cases that also get the
# label `flaky`: they run apart and do not gate CI (docs/testing.md).
# a GoogleTest binary registered with ctest, one ctest entry per test case.
# Every label also gets a build target, icart-tests-<label>, that builds the
# binaries carrying it (and what they depend on): a build of one set of
# tests, as ctest -L <label> runs them (scripts/sanitize.sh uses it).
function(icart_add_gtest name)
  cmake_parse_arguments(A "" "TIMEOUT;RESOURCE_LOCK" "SOURCES;DEPS;LABELS;FLAKY" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  icart_target_options(${name})
  # GCC 12 with the sanitizers' instrumentation reports
  # -Wmismatched-new-delete on a replaced global operator new/delete pair
  # built on malloc/free (tests/robot_agent/agent_core_test.cpp counts
  # allocations so), a valid replacement. ASan checks every allocation and
  # deallocation pair at run time (alloc_dealloc_mismatch), so in sanitizer
  # builds of the tests it stays a warning. So does -Wmaybe-uninitialized:
  # at -O1 with ASan, GCC 12 reports it inside libstdc++'s std::regex
  # (tests/robot_agent/server_test.cpp; a fresh clone's sanitized build
  # stopped there).
  if(ICART_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${name} PRIVATE -Wno-error=mismatched-new-delete -Wno-error=maybe-uninitialized)
  endif()
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 120)
  endif()
  foreach(label IN LISTS A_LABELS)
    if(NOT TARGET icart-tests-${label})
      add_custom_target(icart-tests-${label})
    endif()
    add_dependencies(icart-tests-${label} ${name})
  endforeach()
  # gtest_discover_tests splits list values, so its PROPERTIES take no list:
  # two labels (LABELS planner unit) used to shift every later property by
  # one (the tests lost their second label, TIMEOUT and environment). The
  # labels are set afterwards, from the list of discovered tests, by a
  # script ctest includes after gtest's own.
  set(lock)
  if(A_RESOURCE_LOCK)
    set(lock RESOURCE_LOCK ${A_RESOURCE_LOCK})
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
    TEST_LIST ${name}_TESTS
    PROPERTIES TIMEOUT ${A_TIMEOUT} ${lock}
               # One variable each, for the same reason.
               ENVIRONMENT "ICART_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
               ENVIRONMENT_MODIFICATION "ICART_BIN_DIR=set:${CMAKE_BINARY_DIR}/bin"
    DISCOVERY_TIMEOUT 60)
  if(A_LABELS)
    set(labels_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
    file(WRITE ${labels_file}
      "if(${name}_TESTS)\n"
      "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${A_LABELS}\")\n"
      "endif()\n")
    foreach(test IN LISTS A_FLAKY)
      file(APPEND ${labels_file}
        "list(FIND ${name}_TESTS \"${test}\" at)\n"
        "if(NOT at EQUAL -1)\n"
        "  set_tests_properties(${test} PROPERTIES LABELS \"${A_LABELS};flaky\")\n"
        "endif()\n")
    endforeach()
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_file})
  endif()
endfunction()
