# End-to-end: real icart-server, icart-sim --garage (lockstep) and icart-agent
# processes on 127.0.0.1, brought up by icart::launch. Waits are hang guards.
# A whole garage keeps both cores busy; with ctest -j2 two of them ran at
# once, and the browser test's page timed out beside them. The lock runs one
# whole garage at a time; lighter tests still run beside it.
icart_add_gtest(test_e2e
  SOURCES park_retrieve_test.cpp many_pairs_test.cpp faults_test.cpp
  DEPS icart::launch icart::layout SQLite::SQLite3 nlohmann_json::nlohmann_json
  LABELS e2e TIMEOUT 900 RESOURCE_LOCK whole_garage
  FLAKY E2E.ThreePairsThirtyJobsNoCollisionEveryCarWhereTheDbSays)
add_dependencies(test_e2e icart-server icart-sim icart-agent)
target_compile_options(test_e2e PRIVATE -Wno-null-dereference)
