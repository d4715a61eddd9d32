icart_add_gtest(test_sim_rig SOURCES rig_test.cpp DEPS icart::sim_rig LABELS unit)
