icart_add_gtest(test_sim_rig SOURCES rig_test.cpp DEPS icart::sim_rig LABELS unit)
icart_add_gtest(test_garage_world SOURCES garage_world_test.cpp DEPS icart::sim LABELS unit)
