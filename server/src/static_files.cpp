#include "static_files.hpp"

#include "percent_decode.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <vector>

#include "icart/api/messages.hpp"
#include "icart/server/server.hpp"

namespace icart::server {
namespace fs = std::filesystem;

namespace {

StaticReply error_reply(int status, const char* code, const std::string& msg, const char* field = "") {
  StaticReply r;
  r.status = status;
  r.content_type = "application/json";
  r.body = api::encode(api::ApiError{status, code, field, msg});
  return r;
}

bool inside(const std::string& root, const std::string& p) {
  return p.size() > root.size() && p.compare(0, root.size(), root) == 0 && p[root.size()] == '/';
}

}  // namespace

StaticFiles::StaticFiles(const std::string& root) {
  if (root.empty()) return;
  std::error_code ec;
  const fs::path c = fs::canonical(root, ec);
  if (ec || !fs::is_directory(c, ec)) {
    throw std::runtime_error("web root '" + root + "' is not a directory");
  }
  root_ = c.string();
  while (root_.size() > 1 && root_.back() == '/') root_.pop_back();
}

std::string_view StaticFiles::content_type(std::string_view name) {
  struct Ext {
    std::string_view ext, type;
  };
  static constexpr Ext kTypes[] = {
      {".html", "text/html; charset=utf-8"},  {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},          {".svg", "image/svg+xml"},
      {".png", "image/png"},                  {".ico", "image/x-icon"},
      {".txt", "text/plain; charset=utf-8"},  {".woff2", "font/woff2"},
      {".map", "application/json"},
  };
  for (const auto& e : kTypes) {
    if (name.size() >= e.ext.size() && name.substr(name.size() - e.ext.size()) == e.ext) return e.type;
  }
  return "application/octet-stream";
}

StaticReply StaticFiles::get(std::string_view target, std::string_view if_none_match) const {
  if (!enabled()) return error_reply(404, "not_found", "no such route: " + std::string(target));
  const std::string_view raw = target.substr(0, target.find('?'));
  auto path = percent_decode(raw, false);
  if (!path || path->empty() || (*path)[0] != '/') {
    return error_reply(400, "invalid_value", "malformed path (percent-encoded UTF-8 expected)", "path");
  }
  if (path->find('\0') != std::string::npos || path->find('\\') != std::string::npos) {
    return error_reply(400, "invalid_value", "malformed path", "path");
  }
  // Segments: none may be "", "." or "..", nor a hidden name.
  std::vector<std::string_view> seg;
  std::string_view rest = std::string_view(*path).substr(1);
  while (!rest.empty()) {
    const std::size_t j = rest.find('/');
    const std::string_view s = rest.substr(0, j);
    if (s.empty() || s[0] == '.') return error_reply(404, "not_found", "no such file");
    seg.push_back(s);
    if (j == std::string_view::npos) break;
    rest = rest.substr(j + 1);
    if (rest.empty()) seg.push_back("");  // trailing '/': the folder's index
  }
  std::string rel;
  for (const auto& s : seg) {
    if (!rel.empty()) rel.push_back('/');
    rel.append(s.empty() ? "index.html" : s);
  }
  if (rel.empty()) rel = "index.html";
  std::error_code ec;
  fs::path file = fs::canonical(fs::path(root_) / rel, ec);
  if (!ec && fs::is_directory(file, ec)) file = fs::canonical(file / "index.html", ec);
  if (ec || !inside(root_, file.string()) || !fs::is_regular_file(file, ec)) {
    return error_reply(404, "not_found", "no such file");
  }
  const auto size = fs::file_size(file, ec);
  if (ec || size > kMaxFileBytes) return error_reply(404, "not_found", "no such file");
  const auto mtime = fs::last_write_time(file, ec);
  if (ec) return error_reply(404, "not_found", "no such file");
  StaticReply r;
  const auto ticks = static_cast<unsigned long long>(mtime.time_since_epoch().count());
  char buf[64];
  const int n = std::snprintf(buf, sizeof buf, "W/\"%llx-%llx\"", static_cast<unsigned long long>(size), ticks);
  r.etag.assign(buf, static_cast<std::size_t>(n));
  r.content_type = std::string(content_type(file.filename().string()));
  r.html = file.extension() == ".html";
  if (!if_none_match.empty() && if_none_match == r.etag) {
    r.status = 304;
    return r;
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) return error_reply(404, "not_found", "no such file");
  r.body.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  r.status = 200;
  return r;
}

std::string default_web_root() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const fs::path dir = exe.parent_path().parent_path() / "share" / "icart" / "dashboard";
  return fs::is_directory(dir, ec) ? dir.string() : "";
}

}  // namespace icart::server
