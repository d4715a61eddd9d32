# icart-bench-garage: the garage's throughput in lockstep, simulated time.
icart_add_executable(icart-bench-garage SOURCES bench_garage.cpp
  DEPS CLI11::CLI11 nlohmann_json::nlohmann_json)
add_dependencies(icart-bench-garage icart-demo)
target_compile_options(icart-bench-garage PRIVATE -Wno-null-dereference)
