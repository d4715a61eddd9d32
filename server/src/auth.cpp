#include "auth.hpp"

#include <stdexcept>

#include "icart/api/crypto.hpp"

namespace icart::server {

namespace {
/// Longer bearer values are refused unhashed (a token is 70 characters).
constexpr std::size_t kMaxTokenLength = 256;
}  // namespace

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

bool valid_lifetime(std::int64_t seconds) { return seconds >= 1 && seconds <= kMaxTokenLifetimeS; }

bool expired(const std::optional<std::int64_t>& expires_ms, std::int64_t now_ms) {
  return expires_ms && now_ms >= *expires_ms;
}

std::string TokenAuth::hash(const std::string& token) { return api::sha256_hex(token); }

std::optional<Role> TokenAuth::lookup(const std::string& token) {
  if (token.empty() || token.size() > kMaxTokenLength) return std::nullopt;
  const std::string h = hash(token);
  const auto now = Clock::now();
  auto entry = cached(h, now);
  if (!entry) entry = fetch(h, now);
  if (!entry || expired(entry->expires_ms, db::now_ms())) return std::nullopt;
  return entry->role;
}

std::optional<TokenAuth::Entry> TokenAuth::cached(const std::string& h, Clock::time_point now) {
  std::lock_guard lk(mu_);
  auto it = cache_.find(h);
  if (it == cache_.end() || now - it->second.fetched >= kTokenCacheTtl) return std::nullopt;
  return it->second;
}

std::optional<TokenAuth::Entry> TokenAuth::fetch(const std::string& h, Clock::time_point now) {
  std::uint64_t seen = 0;
  {
    std::lock_guard lk(mu_);
    seen = revocations_;
  }
  std::optional<Entry> e;
  if (auto row = store_.find_token(h)) {
    if (auto role = role_from(row->role)) e = Entry{row->id, *role, row->expires_ms, now};
  }
  std::lock_guard lk(mu_);
  if (!e) cache_.erase(h);
  else if (seen == revocations_) cache_.insert_or_assign(h, *e);
  return e;
}

bool TokenAuth::revoke(std::int64_t id) {
  bool gone = false;
  store_.write([&](db::Tx& tx) { gone = tx.delete_token(id); });
  std::lock_guard lk(mu_);
  ++revocations_;
  std::erase_if(cache_, [id](const auto& kv) { return kv.second.id == id; });
  return gone;
}

IssuedToken TokenAuth::create(db::Store& store, Role role, const std::string& label,
                              std::optional<std::int64_t> lifetime_s) {
  if (lifetime_s && !valid_lifetime(*lifetime_s)) {
    throw std::invalid_argument("a token's lifetime must be 1 to " + std::to_string(kMaxTokenLifetimeS) +
                                " s (10 years)");
  }
  IssuedToken t;
  t.token = "icart_" + api::random_hex(32);
  std::optional<std::int64_t> lifetime_ms;
  if (lifetime_s) lifetime_ms = *lifetime_s * 1000;
  std::int64_t id = 0;
  store.write([&](db::Tx& tx) { id = tx.add_token(hash(t.token), to_string(role), label, lifetime_ms); });
  t.row = *store.token(id);
  return t;
}

}  // namespace icart::server
