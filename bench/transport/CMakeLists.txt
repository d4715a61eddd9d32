# icart-bench-transport: the transport envelope, in process (docs/control.md).
icart_add_executable(icart-bench-transport SOURCES bench_transport.cpp
  DEPS icart::robot_agent icart::sim CLI11::CLI11 nlohmann_json::nlohmann_json)
