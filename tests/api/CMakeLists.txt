icart_add_gtest(icart_api_tests
  SOURCES crypto_test.cpp framing_test.cpp messages_test.cpp robot_protocol_test.cpp
  DEPS icart::api
  LABELS api TIMEOUT 60)
