# icart-bench-api: job API throughput/latency; the load comes from a separate
# process (icart-bench-api-load). Prints one JSON object.
icart_add_executable(icart-bench-api-load
  SOURCES load_main.cpp
  DEPS icart::asio CLI11::CLI11)
# Same Boost-header warnings as in server/CMakeLists.txt.
target_compile_options(icart-bench-api-load PRIVATE -Wno-null-dereference -Wno-maybe-uninitialized)

icart_add_executable(icart-bench-api
  SOURCES bench_main.cpp
  DEPS CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(icart-bench-api PRIVATE ICART_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(icart-bench-api icart-server icart-bench-api-load)
