# End-to-end: real icart-server, icart-sim --garage (lockstep) and icart-agent
# processes on 127.0.0.1, brought up by icart::launch. Waits are hang guards.
icart_add_gtest(test_e2e
  SOURCES park_retrieve_test.cpp many_pairs_test.cpp faults_test.cpp
  DEPS icart::launch icart::layout SQLite::SQLite3 nlohmann_json::nlohmann_json
  LABELS e2e TIMEOUT 900)
add_dependencies(test_e2e icart-server icart-sim icart-agent)
target_compile_options(test_e2e PRIVATE -Wno-null-dereference)
