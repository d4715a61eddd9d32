icart_add_gtest(test_control
  SOURCES impedance_test.cpp estimator_test.cpp caster_test.cpp quintic_test.cpp
  DEPS icart::control LABELS unit)
# Its own binary: it replaces malloc and pthread_mutex_lock to count calls.
icart_add_gtest(test_control_realtime
  SOURCES realtime_test.cpp
  DEPS icart::control ${CMAKE_DL_LIBS} LABELS unit)
