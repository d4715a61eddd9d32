# Browser tests of the dashboard (label `browser`): node + playwright-core
# (from npm, tests/browser/package-lock.json) driving Debian's headless
# Chromium against real processes on 127.0.0.1. Screenshots go to
# <build>/Testing/artifacts/.
find_program(ICART_NODE node)
if(NOT ICART_NODE)
  message(STATUS "node not found: browser tests not registered")
  return()
endif()
set(ICART_BROWSER_ARTIFACTS ${CMAKE_BINARY_DIR}/Testing/artifacts)
set(ICART_BROWSER_ENV
    "ICART_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    "ICART_BIN_DIR=${CMAKE_BINARY_DIR}/bin"
    "ICART_ARTIFACT_DIR=${ICART_BROWSER_ARTIFACTS}")

# The garage the browser test drives, brought up by the launcher.
icart_add_executable(icart-browser-garage
  SOURCES garage_up.cpp
  DEPS icart::launch nlohmann_json::nlohmann_json)

# npm ci once per lock file (a fixture the browser tests need).
add_test(NAME browser.npm_ci COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/npm-ci.sh)
set_tests_properties(browser.npm_ci PROPERTIES LABELS browser TIMEOUT 300 FIXTURES_SETUP icart_browser_deps)

add_test(NAME browser.static_files
  COMMAND ${ICART_NODE} --test --test-reporter=spec ${CMAKE_CURRENT_SOURCE_DIR}/static.test.mjs
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(browser.static_files PROPERTIES LABELS browser TIMEOUT 120
  FIXTURES_REQUIRED icart_browser_deps ENVIRONMENT "${ICART_BROWSER_ENV}")
add_test(NAME browser.dashboard
  COMMAND ${ICART_NODE} --test --test-reporter=spec --test-timeout=600000 ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.test.mjs
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
# One whole garage at a time (tests/e2e/CMakeLists.txt): its page's
# screenshot timed out at 30 s while two e2e garages loaded both cores.
set_tests_properties(browser.dashboard PROPERTIES LABELS "browser;flaky" TIMEOUT 660 RESOURCE_LOCK whole_garage
  FIXTURES_REQUIRED icart_browser_deps ENVIRONMENT "${ICART_BROWSER_ENV}")
