icart_add_gtest(test_experiment
  SOURCES outcomes_test.cpp config_test.cpp
  DEPS icart::experiment nlohmann_json::nlohmann_json LABELS integration TIMEOUT 300)
add_dependencies(test_experiment icart-experiment)
