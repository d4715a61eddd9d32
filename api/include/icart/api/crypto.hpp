#pragma once
// SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104), written here so that the
// project needs no crypto library. Used for robot challenge-response and for
// storing API tokens hashed. Not constant-time beyond what the algorithms
// are; use constant_time_equal to compare MACs.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace icart::api {

using Digest256 = std::array<std::uint8_t, 32>;

/// Streaming SHA-256.
class Sha256 {
 public:
  Sha256();
  void update(const void* data, std::size_t n);
  void update(std::string_view s) { update(s.data(), s.size()); }
  Digest256 finish();  ///< the object must be reset() before reuse

  void reset();

 private:
  void block(const std::uint8_t* p);
  std::array<std::uint32_t, 8> h_{};
  std::array<std::uint8_t, 64> buf_{};
  std::size_t fill_ = 0;
  std::uint64_t total_ = 0;
};

Digest256 sha256(std::string_view data);
Digest256 hmac_sha256(std::string_view key, std::string_view message);
std::string to_hex(const std::uint8_t* p, std::size_t n);
inline std::string to_hex(const Digest256& d) { return to_hex(d.data(), d.size()); }
std::string sha256_hex(std::string_view data);
std::string hmac_sha256_hex(std::string_view key, std::string_view message);
/// Compares without early exit (length is not hidden).
bool constant_time_equal(std::string_view a, std::string_view b);
/// n bytes from the OS random source (getrandom / /dev/urandom), hex encoded.
std::string random_hex(std::size_t n_bytes);

}  // namespace icart::api
