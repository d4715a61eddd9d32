#pragma once
// Bearer-token authentication. Tokens are random ("icart_" + 64 hex digits)
// and only their SHA-256 is stored; the server hashes what it is sent and
// looks the hash up (cached in memory after the first hit).
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "icart/db/store.hpp"

namespace icart::server {

enum class Role { viewer = 0, operator_ = 1, admin = 2 };
std::optional<Role> role_from(const std::string& s);
const char* to_string(Role r);

class TokenAuth {
 public:
  explicit TokenAuth(db::Store& store) : store_(store) {}
  /// The token's role, or nothing for an unknown token.
  std::optional<Role> lookup(const std::string& token);
  /// Creates a token and stores its hash; returns the token (shown once).
  static std::string create(db::Store& store, Role role, const std::string& label);
  static std::string hash(const std::string& token);

 private:
  db::Store& store_;
  std::mutex mu_;
  std::unordered_map<std::string, Role> cache_;
};

}  // namespace icart::server
