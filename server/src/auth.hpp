#pragma once
// Bearer-token authentication. Tokens are random ("icart_" + 64 hex digits)
// and only their SHA-256 is stored; the server hashes what it is sent and
// looks the hash up. A token found is trusted for kTokenCacheTtl before the
// database is asked again, so a token revoked by another process on the same
// DB file (`icart-server token revoke`) is refused within that time; one
// revoked through this TokenAuth (DELETE /api/v1/tokens/{id}) at once. A
// token's expiry is checked on every request.
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "icart/db/store.hpp"

namespace icart::server {

enum class Role { viewer = 0, operator_ = 1, admin = 2 };
std::optional<Role> role_from(const std::string& s);
const char* to_string(Role r);

/// How long a looked-up token is trusted without asking the database. The
/// requirement is that a revoked token is refused within 1 s; a quarter of
/// that leaves the rest for the request that finds it gone.
inline constexpr std::chrono::milliseconds kTokenCacheTtl{250};
/// The longest lifetime a token may be given: 10 years of 365 days, in s.
inline constexpr std::int64_t kMaxTokenLifetimeS = 10LL * 365 * 24 * 3600;
/// True for a lifetime a token may be given (1 s to kMaxTokenLifetimeS).
bool valid_lifetime(std::int64_t seconds);
/// True when a token with this expiry is expired at now_ms (never without one).
bool expired(const std::optional<std::int64_t>& expires_ms, std::int64_t now_ms);

/// A token just created: the token itself (shown once) and its stored row.
struct IssuedToken {
  std::string token;
  db::TokenRow row;
};

class TokenAuth {
 public:
  explicit TokenAuth(db::Store& store) : store_(store) {}
  /// The token's role; nothing for an unknown, revoked or expired token.
  std::optional<Role> lookup(const std::string& token);
  /// Deletes the token's row and forgets it at once; false if there is none.
  bool revoke(std::int64_t id);
  /// Creates a token and stores its hash; lifetime_s (valid_lifetime, else
  /// std::invalid_argument) sets its expiry, nothing: it never expires.
  static IssuedToken create(db::Store& store, Role role, const std::string& label,
                            std::optional<std::int64_t> lifetime_s = std::nullopt);
  static std::string hash(const std::string& token);

 private:
  using Clock = std::chrono::steady_clock;
  struct Entry {
    std::int64_t id = 0;
    Role role = Role::viewer;
    std::optional<std::int64_t> expires_ms;
    Clock::time_point fetched;
  };
  std::optional<Entry> cached(const std::string& hash, Clock::time_point now);
  std::optional<Entry> fetch(const std::string& hash, Clock::time_point now);

  db::Store& store_;
  std::mutex mu_;
  std::unordered_map<std::string, Entry> cache_;
  std::uint64_t revocations_ = 0;  ///< a fetch that saw one happen meanwhile does not cache
};

}  // namespace icart::server
