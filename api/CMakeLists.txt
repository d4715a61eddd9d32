# Module 'api': one definition of every job-API and robot-protocol message,
# their JSON encoding and validation, the robot-protocol framing, and the
# SHA-256/HMAC used for robot and token authentication (OpenSSL's libcrypto).
# nlohmann_json and OpenSSL stay private: public headers speak std::string.
icart_add_library(api
  SOURCES
    src/messages.cpp
    src/robot_protocol.cpp
    src/framing.cpp
    src/crypto.cpp
  PRIVATE_DEPS icart::layout nlohmann_json::nlohmann_json OpenSSL::Crypto)
# Only OpenSSL 3.0's current API: a deprecated call does not compile, in the
# GCC build (-Werror) as in the clang fuzz build (warnings allowed).
target_compile_definitions(icart_api PRIVATE OPENSSL_API_COMPAT=30000 OPENSSL_NO_DEPRECATED)
