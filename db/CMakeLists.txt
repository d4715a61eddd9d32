# Module 'db': the SQLite store (schema, migrations, transactions). SQLite is
# private to this target; the public header speaks icart::api types.
icart_add_library(db
  SOURCES src/store.cpp
  PUBLIC_DEPS icart::api
  PRIVATE_DEPS SQLite::SQLite3)
