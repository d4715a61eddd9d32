icart_add_gtest(test_layout
  SOURCES layout_test.cpp geometry_test.cpp trajectory_test.cpp car_mass_test.cpp
  DEPS icart::layout
  LABELS layout unit
  TIMEOUT 60)
