icart_add_executable(icart-bench-sim SOURCES bench_sim.cpp
  DEPS icart::sim icart::robot_agent nlohmann_json::nlohmann_json Threads::Threads)
add_dependencies(icart-bench-sim icart-sim icart-agent)
