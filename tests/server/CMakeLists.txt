# Server tests start real icart-server processes on 127.0.0.1 (port 0, temp DB).
icart_add_gtest(icart_server_tests
  SOURCES rest_test.cpp gateway_test.cpp crash_test.cpp openapi_test.cpp flow_test.cpp icartctl_test.cpp
          robot_authorisation_test.cpp token_test.cpp limits_test.cpp
          dashboard_api_test.cpp planner_adapter_test.cpp
          wal_test.cpp
  DEPS icart::api icart::server nlohmann_json::nlohmann_json
  LABELS server TIMEOUT 120)
add_dependencies(icart_server_tests icart-server icartctl)
# GCC 12 reports false -Wrestrict on std::string concatenation (GCC bug 105651).
target_compile_options(icart_server_tests PRIVATE -Wno-restrict)
