icart_add_gtest(test_settings SOURCES strict_json_test.cpp DEPS icart::settings nlohmann_json::nlohmann_json LABELS unit)
