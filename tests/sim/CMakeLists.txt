icart_add_gtest(test_sim_rig SOURCES rig_test.cpp DEPS icart::sim_rig LABELS unit)
icart_add_gtest(test_garage_world SOURCES garage_world_test.cpp DEPS icart::sim LABELS unit)
icart_add_gtest(test_garage_server SOURCES garage_server_test.cpp
  DEPS icart::launch icart::sim nlohmann_json::nlohmann_json LABELS integration TIMEOUT 60)
add_dependencies(test_garage_server icart-sim)
