#pragma once
// The dashboard's static files (dashboard/ in the source tree), served at /
// by the HTTP listener. Read-only; every path is confined to the web root:
// "..", "." and hidden segments, backslashes and NUL bytes are refused, and
// the resolved file (symlinks followed) must lie inside the root.
#include <cstdint>
#include <string>
#include <string_view>

namespace icart::server {

struct StaticReply {
  int status = 404;
  std::string body;           ///< file content, or a JSON error
  std::string content_type;   ///< "application/json" for errors
  std::string etag;           ///< weak ETag of a served or unchanged file
  bool html = false;          ///< the page itself (gets the CSP header)
};

class StaticFiles {
 public:
  /// root "" disables static serving (every lookup is 404). Throws
  /// std::runtime_error if root is given but is not a directory.
  explicit StaticFiles(const std::string& root);
  [[nodiscard]] bool enabled() const { return !root_.empty(); }
  [[nodiscard]] const std::string& root() const { return root_; }

  /// A GET/HEAD of `target` (path and query). 200 with the file, 304 if
  /// if_none_match equals its ETag, 400 for a malformed path, 404 otherwise.
  [[nodiscard]] StaticReply get(std::string_view target, std::string_view if_none_match) const;

  /// Content type for a file name, by extension (application/octet-stream if unknown).
  static std::string_view content_type(std::string_view name);

  static constexpr std::uintmax_t kMaxFileBytes = 16u << 20;

 private:
  std::string root_;  ///< canonical, no trailing '/'; "" when disabled
};

}  // namespace icart::server
