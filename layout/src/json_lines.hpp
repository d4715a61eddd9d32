#pragma once
// Maps each value of a (syntactically valid) JSON text to the line it starts on,
// so that semantic errors can name their line. nlohmann 3.11 reports positions
// only for syntax errors.
#include <string>
#include <string_view>
#include <unordered_map>

namespace icart::layout::detail {

class JsonLines {
 public:
  explicit JsonLines(std::string_view text);
  /// Line of the value at display path `field` ("slots[3].pose.x"); falls back to the
  /// nearest enclosing value; 0 when nothing matches.
  int line_of(const std::string& field) const;

 private:
  void value(const std::string& path);
  void skip_ws();
  void string_token(std::string* out);
  std::string_view t_;
  std::size_t i_ = 0;
  int line_ = 1;
  std::unordered_map<std::string, int> lines_;
};

}  // namespace icart::layout::detail
