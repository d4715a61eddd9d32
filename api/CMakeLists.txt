# Module 'api': one definition of every job-API and robot-protocol message,
# their JSON encoding and validation, the robot-protocol framing, and the
# SHA-256/HMAC used for robot and token authentication. nlohmann_json stays
# private: public headers speak std::string.
icart_add_library(api
  SOURCES
    src/messages.cpp
    src/robot_protocol.cpp
    src/framing.cpp
    src/crypto.cpp
  PRIVATE_DEPS icart::layout nlohmann_json::nlohmann_json)
