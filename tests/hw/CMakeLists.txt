icart_add_gtest(test_hw SOURCES protocol_test.cpp DEPS icart::hw icart::robot_agent LABELS unit)
