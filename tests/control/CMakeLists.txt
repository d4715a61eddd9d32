icart_add_gtest(test_control
  SOURCES impedance_test.cpp estimator_test.cpp caster_test.cpp quintic_test.cpp load_test.cpp anchor_test.cpp settings_test.cpp pair_loop_test.cpp pose_filter_test.cpp
  DEPS icart::control icart::settings LABELS unit)
# Its own binary: it replaces malloc and pthread_mutex_lock to count calls.
# Sanitizers interpose those too, so it is built in plain builds only.
if(NOT ICART_SANITIZE)
  icart_add_gtest(test_control_realtime
    SOURCES realtime_test.cpp
    DEPS icart::control ${CMAKE_DL_LIBS} LABELS unit realtime)
endif()
