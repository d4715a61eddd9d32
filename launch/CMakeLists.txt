# launch: brings up a whole simulated garage (icart-server, icart-sim --garage,
# one icart-agent per robot) on 127.0.0.1 from a garage file, with a REST
# client, the simulator's control channel, fault injection and an orderly
# stop. Used by icart-demo, the end-to-end tests and icart-bench-garage. It
# starts the programs; it links none of the modules they are built from.
icart_add_library(launch
  SOURCES src/child.cpp src/rest.cpp src/garage.cpp
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
