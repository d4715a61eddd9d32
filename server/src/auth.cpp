#include "auth.hpp"

#include "icart/api/crypto.hpp"

namespace icart::server {

std::optional<Role> role_from(const std::string& s) {
  if (s == "viewer") return Role::viewer;
  if (s == "operator") return Role::operator_;
  if (s == "admin") return Role::admin;
  return std::nullopt;
}
const char* to_string(Role r) {
  switch (r) {
    case Role::viewer: return "viewer";
    case Role::operator_: return "operator";
    case Role::admin: return "admin";
  }
  return "viewer";
}

std::string TokenAuth::hash(const std::string& token) { return api::sha256_hex(token); }

std::optional<Role> TokenAuth::lookup(const std::string& token) {
  if (token.empty() || token.size() > 256) return std::nullopt;
  const std::string h = hash(token);
  {
    std::lock_guard lk(mu_);
    auto it = cache_.find(h);
    if (it != cache_.end()) return it->second;
  }
  auto row = store_.find_token(h);
  if (!row) return std::nullopt;
  auto role = role_from(row->role);
  if (!role) return std::nullopt;
  std::lock_guard lk(mu_);
  cache_.emplace(h, *role);
  return role;
}

std::string TokenAuth::create(db::Store& store, Role role, const std::string& label) {
  const std::string token = "icart_" + api::random_hex(32);
  store.write([&](db::Tx& tx) { tx.add_token(hash(token), to_string(role), label); });
  return token;
}

}  // namespace icart::server
