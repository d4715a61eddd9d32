#include "icart/api/crypto.hpp"

#include <openssl/crypto.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <sys/random.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace icart::api {
namespace {

// OpenSSL's error queue as text, emptied, for an exception's message.
[[noreturn]] void throw_openssl_error(const char* what) {
  std::string msg = std::string("crypto: ") + what + " failed";
  const unsigned long code = ERR_get_error();
  if (code != 0) {
    char text[256];
    ERR_error_string_n(code, text, sizeof text);
    msg += ": ";
    msg += text;
  }
  ERR_clear_error();
  throw std::runtime_error(msg);
}

// OpenSSL 3.0's one-shot HMAC() fails on a null key even of length 0 (an
// empty std::string_view may have a null data()); this is a valid address
// for every zero-length input.
const unsigned char kNothing = 0;
const unsigned char* nonnull_bytes(std::string_view s) {
  return s.empty() ? &kNothing : reinterpret_cast<const unsigned char*>(s.data());
}

}  // namespace

struct Sha256::Impl {
  Impl() : ctx(EVP_MD_CTX_new()) {
    if (ctx == nullptr) throw_openssl_error("EVP_MD_CTX_new");
  }
  ~Impl() { EVP_MD_CTX_free(ctx); }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void init() {
    if (EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) != 1) {
      throw_openssl_error("EVP_DigestInit_ex(SHA-256)");
    }
  }

  EVP_MD_CTX* ctx;
};

Sha256::Sha256() { reset(); }
Sha256::~Sha256() = default;
Sha256::Sha256(Sha256&& other) noexcept = default;
Sha256& Sha256::operator=(Sha256&& other) noexcept = default;

Sha256::Sha256(const Sha256& other) : impl_(std::make_unique<Impl>()) {
  if (other.impl_ == nullptr) {
    impl_->init();
  } else if (EVP_MD_CTX_copy_ex(impl_->ctx, other.impl_->ctx) != 1) {
    throw_openssl_error("EVP_MD_CTX_copy_ex");
  }
}

Sha256& Sha256::operator=(const Sha256& other) {
  if (this != &other) {
    Sha256 copy(other);
    impl_ = std::move(copy.impl_);
  }
  return *this;
}

Sha256::Impl& Sha256::impl() {
  if (impl_ == nullptr) {  // moved from
    impl_ = std::make_unique<Impl>();
    impl_->init();
  }
  return *impl_;
}

void Sha256::reset() {
  if (impl_ == nullptr) impl_ = std::make_unique<Impl>();
  impl_->init();
}

void Sha256::update(const void* data, std::size_t n) {
  if (n == 0) return;
  if (EVP_DigestUpdate(impl().ctx, data, n) != 1) throw_openssl_error("EVP_DigestUpdate");
}

Digest256 Sha256::finish() {
  Digest256 out{};
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(impl().ctx, out.data(), &len) != 1 || len != out.size()) {
    throw_openssl_error("EVP_DigestFinal_ex");
  }
  impl_->init();
  return out;
}

Digest256 sha256(std::string_view data) {
  Digest256 out{};
  unsigned int len = 0;
  if (EVP_Digest(nonnull_bytes(data), data.size(), out.data(), &len, EVP_sha256(), nullptr) != 1 ||
      len != out.size()) {
    throw_openssl_error("EVP_Digest(SHA-256)");
  }
  return out;
}

Digest256 hmac_sha256(std::string_view key, std::string_view message) {
  if (key.size() > static_cast<std::size_t>(INT_MAX)) {
    throw std::invalid_argument("crypto: HMAC key longer than INT_MAX bytes");
  }
  Digest256 out{};
  unsigned int len = 0;
  if (HMAC(EVP_sha256(), nonnull_bytes(key), static_cast<int>(key.size()), nonnull_bytes(message),
           message.size(), out.data(), &len) == nullptr ||
      len != out.size()) {
    throw_openssl_error("HMAC(SHA-256)");
  }
  return out;
}

std::string to_hex(const std::uint8_t* p, std::size_t n) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (std::size_t i = 0; i < n; ++i) {
    s[2 * i] = kHex[p[i] >> 4];
    s[2 * i + 1] = kHex[p[i] & 15];
  }
  return s;
}

std::string sha256_hex(std::string_view data) { return to_hex(sha256(data)); }
std::string hmac_sha256_hex(std::string_view key, std::string_view message) {
  return to_hex(hmac_sha256(key, message));
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  return a.empty() || CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

std::string random_hex(std::size_t n_bytes) {
  std::string raw(n_bytes, '\0');
  std::size_t got = 0;
  while (got < n_bytes) {
    const ssize_t r = getrandom(raw.data() + got, n_bytes - got, 0);
    if (r < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("getrandom failed: ") + std::strerror(errno));
    }
    got += static_cast<std::size_t>(r);
  }
  return to_hex(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
}

}  // namespace icart::api
