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
  if(ICART_SANITIZE)
    target_compile_options(${tgt} PRIVATE -fsanitize=${ICART_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_link_options(${tgt} PRIVATE -fsanitize=${ICART_SANITIZE})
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
function(icart_add_executable name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS})
  icart_target_options(${name})
endfunction()

# icart_add_gtest(<name> SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s]):
# a GoogleTest binary registered with ctest, one ctest entry per test case.
function(icart_add_gtest name)
  cmake_parse_arguments(A "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  icart_target_options(${name})
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 120)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
    PROPERTIES LABELS "${A_LABELS}" TIMEOUT ${A_TIMEOUT}
               # One variable each: gtest_discover_tests splits list values.
               ENVIRONMENT "ICART_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
               ENVIRONMENT_MODIFICATION "ICART_BIN_DIR=set:${CMAKE_BINARY_DIR}/bin"
    DISCOVERY_TIMEOUT 60)
endfunction()
