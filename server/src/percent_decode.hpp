#pragma once
// Percent-decoding of URL parts, shared by the API router and the static files.
#include <charconv>
#include <optional>
#include <string>
#include <string_view>

#include "icart/api/messages.hpp"

namespace icart::server {

inline bool is_hex_digit(char c) {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

/// Decodes %XX escapes (two hex digits); nothing if one is malformed or the
/// text is not UTF-8 (the API's text is JSON, which is UTF-8: what is not
/// can neither name anything nor be quoted back). `plus_is_space`: a query
/// component (application/x-www-form-urlencoded), where '+' is a space; in a
/// path '+' is itself.
inline std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size() || !is_hex_digit(s[i + 1]) || !is_hex_digit(s[i + 2])) return std::nullopt;
      int v = 0;
      std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16);
      out.push_back(static_cast<char>(v));
      i += 2;
    } else if (s[i] == '+' && plus_is_space) {
      out.push_back(' ');
    } else {
      out.push_back(s[i]);
    }
  }
  if (!api::valid_utf8(out)) return std::nullopt;
  return out;
}

}  // namespace icart::server
