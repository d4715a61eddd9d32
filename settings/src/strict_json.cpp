#include "icart/settings/strict_json.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace icart::settings {

using nlohmann::json;

namespace {

std::string type_name(const json& j) {
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_array()) return "an array of " + std::to_string(j.size());
  if (j.is_object()) return "an object";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  return "null";
}

bool is_matrix3(const json& j) {
  if (!j.is_array() || j.size() != 3) return false;
  for (const auto& row : j)
    if (!row.is_array() || row.size() != 3) return false;
  return true;
}

bool all_numbers(const json& j) {
  for (const auto& v : j)
    if (!v.is_number()) return false;
  return true;
}

json diagonal(const json& d) {
  json m = json::array();
  for (std::size_t r = 0; r < 3; ++r) {
    json row = json::array({0.0, 0.0, 0.0});
    row[r] = d[r];
    m.push_back(row);
  }
  return m;
}

struct Overlay {
  std::string_view source;

  void fail(const std::string& key, const std::string& what) const { refuse(source, key, what); }

  void array(json& def, const json& value, const std::string& key) const {
    if (is_matrix3(def) && value.is_array() && value.size() == 3 && value[0].is_number()) {
      if (!all_numbers(value)) fail(key, "must be a 3x3 matrix or its diagonal of 3 numbers");
      def = diagonal(value);
      return;
    }
    if (!value.is_array() || value.size() != def.size())
      fail(key, "must be an array of " + std::to_string(def.size()) + ", not " + type_name(value));
    for (std::size_t i = 0; i < def.size(); ++i) {
      if (!def[i].is_array()) {
        if (!value[i].is_number()) fail(key, "must contain numbers only");
        continue;
      }
      if (!value[i].is_array() || value[i].size() != def[i].size())
        fail(key, "must be an array of " + std::to_string(def.size()) + " arrays of " +
                      std::to_string(def[i].size()) + " numbers");
      if (!all_numbers(value[i])) fail(key, "must contain numbers only");
    }
    def = value;
  }

  void scalar(json& def, const json& value, const std::string& key) const {
    if (def.is_number_integer() || def.is_number_unsigned()) {
      if (!value.is_number_integer() && !value.is_number_unsigned()) fail(key, "must be an integer, not " + type_name(value));
    } else if (def.is_number()) {
      if (!value.is_number()) fail(key, "must be a number, not " + type_name(value));
    } else if (def.is_string()) {
      if (!value.is_string()) fail(key, "must be a string, not " + type_name(value));
    } else if (def.is_boolean()) {
      if (!value.is_boolean()) fail(key, "must be true or false, not " + type_name(value));
    } else {
      fail(key, "has an unsupported type");
    }
    def = value;
  }

  void object(json& base, const json& user, const std::string& path) const {
    if (!user.is_object()) fail(path.empty() ? "(top level)" : path, "must be an object");
    for (const auto& [key, value] : user.items()) {
      const std::string full = path.empty() ? key : path + "." + key;
      if (!base.contains(key)) fail(full, "is not a known key");
      json& def = base[key];
      if (def.is_object())
        object(def, value, full);
      else if (def.is_array())
        array(def, value, full);
      else
        scalar(def, value, full);
    }
  }
};

}  // namespace

void refuse(std::string_view source, std::string_view key, std::string_view what) {
  throw SettingsError(std::string(source) + ": '" + std::string(key) + "' " + std::string(what));
}

std::string overlay(std::string_view defaults_json, std::string_view user_json, std::string_view source,
                    std::string_view path) {
  json base = json::parse(defaults_json);
  json user;
  try {
    user = json::parse(user_json);
  } catch (const json::parse_error& e) {
    throw SettingsError(std::string(source) + ": not valid JSON: " + e.what());
  }
  Overlay{source}.object(base, user, std::string(path));
  return base.dump();
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SettingsError(path + ": cannot be read");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace icart::settings
