#pragma once
// SHA-256 and HMAC-SHA256, computed by OpenSSL's libcrypto (linked PRIVATE to
// icart::api; this header names no OpenSSL type). Used for robot
// challenge-response and for storing API tokens hashed; compare MACs with
// constant_time_equal.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace icart::api {

using Digest256 = std::array<std::uint8_t, 32>;

/// Streaming SHA-256 (an OpenSSL digest context). Copying copies the state
/// hashed so far; a moved-from object starts a new digest.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256& other);
  Sha256& operator=(const Sha256& other);
  Sha256(Sha256&& other) noexcept;
  Sha256& operator=(Sha256&& other) noexcept;

  void update(const void* data, std::size_t n);
  void update(std::string_view s) { update(s.data(), s.size()); }
  /// The digest of what was hashed; the object then starts a new digest
  /// (as after reset()).
  Digest256 finish();

  void reset();

 private:
  struct Impl;
  Impl& impl();
  std::unique_ptr<Impl> impl_;
};

Digest256 sha256(std::string_view data);
Digest256 hmac_sha256(std::string_view key, std::string_view message);
std::string to_hex(const std::uint8_t* p, std::size_t n);
inline std::string to_hex(const Digest256& d) { return to_hex(d.data(), d.size()); }
std::string sha256_hex(std::string_view data);
std::string hmac_sha256_hex(std::string_view key, std::string_view message);
/// Whether a and b are equal. Inputs of different lengths are unequal,
/// whatever their content (length is not hidden); inputs of one length are
/// compared by CRYPTO_memcmp, in time independent of where they differ.
bool constant_time_equal(std::string_view a, std::string_view b);
/// n bytes from the kernel's random source (getrandom(2), blocking only until
/// it is seeded at boot), hex encoded; throws std::runtime_error if it fails.
std::string random_hex(std::size_t n_bytes);

}  // namespace icart::api
