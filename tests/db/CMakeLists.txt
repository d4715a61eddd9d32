icart_add_gtest(icart_db_tests
  SOURCES store_test.cpp
  DEPS icart::db SQLite::SQLite3
  LABELS db TIMEOUT 60)
