#pragma once
// Strict field-by-field JSON reading with errors that name the field.
// Internal to icart_api.
#include <nlohmann/json.hpp>

#include <cmath>
#include <initializer_list>
#include <optional>
#include <string>

#include "icart/api/messages.hpp"

namespace icart::api::detail {

using json = nlohmann::json;

class Reader {
 public:
  Reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {}

  /// The value must be an object with only the given keys.
  bool object(std::initializer_list<const char*> allowed) {
    if (!j_.is_object()) return fail(400, "wrong_type", path_, "must be a JSON object");
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      bool known = false;
      for (const char* k : allowed) known = known || it.key() == k;
      if (!known) return fail(400, "unknown_field", sub(it.key()), "unknown field");
    }
    return true;
  }

  const json* get(const char* key, bool required) {
    if (bad_) return nullptr;
    auto it = j_.find(key);
    if (it == j_.end() || (it->is_null() && !required)) {
      if (required) fail(400, "missing_field", sub(key), "required field is missing");
      return nullptr;
    }
    return &*it;
  }

  std::optional<std::string> str(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (!v) return std::nullopt;
    if (!v->is_string()) {
      fail(400, "wrong_type", sub(key), "must be a string");
      return std::nullopt;
    }
    return v->get<std::string>();
  }
  std::optional<double> num(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (!v) return std::nullopt;
    if (!v->is_number()) {
      fail(400, "wrong_type", sub(key), "must be a number");
      return std::nullopt;
    }
    const double d = v->get<double>();
    if (!std::isfinite(d)) {
      fail(400, "invalid_value", sub(key), "must be finite");
      return std::nullopt;
    }
    return d;
  }
  std::optional<std::int64_t> integer(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (!v) return std::nullopt;
    if (!v->is_number_integer()) {
      fail(400, "wrong_type", sub(key), "must be an integer");
      return std::nullopt;
    }
    return v->get<std::int64_t>();
  }
  std::optional<bool> boolean(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (!v) return std::nullopt;
    if (!v->is_boolean()) {
      fail(400, "wrong_type", sub(key), "must be true or false");
      return std::nullopt;
    }
    return v->get<bool>();
  }
  const json* obj(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (v && !v->is_object()) {
      fail(400, "wrong_type", sub(key), "must be an object");
      return nullptr;
    }
    return v;
  }
  const json* arr(const char* key, bool required = true) {
    const json* v = get(key, required);
    if (v && !v->is_array()) {
      fail(400, "wrong_type", sub(key), "must be an array");
      return nullptr;
    }
    return v;
  }

  bool fail(int status, std::string code, std::string field, std::string message) {
    if (!bad_) {
      bad_ = true;
      err_ = ApiError{status, std::move(code), std::move(field), std::move(message)};
    }
    return false;
  }
  /// Copies a nested reader's error.
  bool absorb(const Reader& r) {
    if (r.bad() && !bad_) {
      bad_ = true;
      err_ = r.error();
    }
    return !bad_;
  }

  std::string sub(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  std::string index(std::size_t i) const { return path_ + "[" + std::to_string(i) + "]"; }
  [[nodiscard]] bool bad() const { return bad_; }
  [[nodiscard]] const ApiError& error() const { return err_; }
  const json& value() const { return j_; }

 private:
  const json& j_;
  std::string path_;
  bool bad_ = false;
  ApiError err_;
};

/// Parses text; a syntax error becomes an ApiError (field "").
inline std::optional<json> parse_text(std::string_view text, ApiError& err) {
  if (!valid_utf8(text)) {
    err = ApiError{400, "malformed_json", "", "not valid UTF-8"};
    return std::nullopt;
  }
  json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    err = ApiError{400, "malformed_json", "", "body is not valid JSON"};
    return std::nullopt;
  }
  return j;
}

/// The JSON text of a value. Text that is not UTF-8 (no decoder lets any in,
/// but a message may quote what a client sent) comes out with U+FFFD in its
/// place: dump() would throw, and the caller would send no answer at all.
inline std::string to_text(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

template <class T>
Parsed<T> failed(const ApiError& e) {
  Parsed<T> p;
  p.error = e;
  return p;
}
template <class T>
Parsed<T> success(T v) {
  Parsed<T> p;
  p.value = std::move(v);
  return p;
}

}  // namespace icart::api::detail
