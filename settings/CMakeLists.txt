# settings: the strict reader of our JSON configuration files (a module's
# defaults as a document, a user's file laid over it). No other module.
icart_add_library(settings
  SOURCES src/strict_json.cpp
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
