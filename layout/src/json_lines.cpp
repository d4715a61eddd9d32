#include "json_lines.hpp"

namespace icart::layout::detail {

JsonLines::JsonLines(std::string_view text) : t_(text) {
  skip_ws();
  if (i_ < t_.size()) value("");
}

void JsonLines::skip_ws() {
  while (i_ < t_.size()) {
    const char c = t_[i_];
    if (c == '\n') {
      ++line_;
    } else if (c != ' ' && c != '\t' && c != '\r') {
      break;
    }
    ++i_;
  }
}

void JsonLines::string_token(std::string* out) {
  ++i_;  // opening quote
  while (i_ < t_.size() && t_[i_] != '"') {
    if (t_[i_] == '\\' && i_ + 1 < t_.size()) {
      if (out) out->push_back(t_[i_ + 1]);
      i_ += 2;
      continue;
    }
    if (out) out->push_back(t_[i_]);
    ++i_;
  }
  ++i_;  // closing quote
}

void JsonLines::value(const std::string& path) {
  lines_.emplace(path, line_);
  if (i_ >= t_.size()) return;
  const char c = t_[i_];
  if (c == '{') {
    ++i_;
    skip_ws();
    while (i_ < t_.size() && t_[i_] != '}') {
      std::string key;
      if (t_[i_] != '"') return;  // not valid JSON; nlohmann reports it
      string_token(&key);
      skip_ws();
      ++i_;  // ':'
      skip_ws();
      value(path.empty() ? key : path + "." + key);
      skip_ws();
      if (i_ < t_.size() && t_[i_] == ',') {
        ++i_;
        skip_ws();
      }
    }
    ++i_;
  } else if (c == '[') {
    ++i_;
    skip_ws();
    int k = 0;
    while (i_ < t_.size() && t_[i_] != ']') {
      value(path + "[" + std::to_string(k++) + "]");
      skip_ws();
      if (i_ < t_.size() && t_[i_] == ',') {
        ++i_;
        skip_ws();
      }
    }
    ++i_;
  } else if (c == '"') {
    string_token(nullptr);
  } else {
    while (i_ < t_.size() && t_[i_] != ',' && t_[i_] != '}' && t_[i_] != ']' && t_[i_] != '\n' &&
           t_[i_] != ' ' && t_[i_] != '\t' && t_[i_] != '\r')
      ++i_;
  }
}

int JsonLines::line_of(const std::string& field) const {
  std::string f = field;
  while (true) {
    if (auto it = lines_.find(f); it != lines_.end()) return it->second;
    if (f.empty()) return 0;
    const auto cut = f.find_last_of(".[");
    f = cut == std::string::npos ? std::string() : f.substr(0, cut);
  }
}

}  // namespace icart::layout::detail
