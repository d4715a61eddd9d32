# icart-bench-planner: full park jobs on garages/large.json, ours vs a reference shortest
# path vs plain OMPL RRTConnect; prints one JSON object.
icart_add_executable(icart-bench-planner
  SOURCES bench_planner.cpp
  DEPS icart::planner nlohmann_json::nlohmann_json CLI11::CLI11)
