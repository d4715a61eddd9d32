icart_add_executable(icart-bench-control SOURCES bench_control.cpp
  DEPS icart::experiment benchmark::benchmark)
