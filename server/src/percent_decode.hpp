#pragma once
// Percent-decoding of URL parts, shared by the API router and the static files.
#include <charconv>
#include <optional>
#include <string>
#include <string_view>

namespace icart::server {

/// Decodes %XX escapes; nothing if one is malformed. `plus_is_space`: a
/// query component (application/x-www-form-urlencoded), where '+' is a
/// space; in a path '+' is itself.
inline std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size()) return std::nullopt;
      int v = 0;
      auto [p, ec] = std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16);
      if (ec != std::errc() || p != s.data() + i + 3) return std::nullopt;
      out.push_back(static_cast<char>(v));
      i += 2;
    } else if (s[i] == '+' && plus_is_space) {
      out.push_back(' ');
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

}  // namespace icart::server
