# icart-demo: the README's main command. Brings up a simulated garage through
# icart::launch, runs a sequence of park and retrieve jobs through the REST
# API, shows their progress and a live SVG of the garage, prints a summary.
icart_add_executable(icart-demo SOURCES apps/icart_demo.cpp apps/svg.cpp
  DEPS icart::launch icart::layout CLI11::CLI11 nlohmann_json::nlohmann_json)
add_dependencies(icart-demo icart-server icart-sim icart-agent)
# GCC 12 -O2 reports a false -Wnull-dereference inside nlohmann::json's inlined
# value() (json.hpp:1360); it is not in our code.
target_compile_options(icart-demo PRIVATE -Wno-null-dereference)
