#include "icart/api/crypto.hpp"

#include <gtest/gtest.h>

#include <string>
#include <utility>

using namespace icart::api;

TEST(Sha256, NistVectors) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  // One million 'a' (FIPS 180-2 appendix B.3), fed in odd-sized pieces.
  Sha256 h;
  const std::string chunk(997, 'a');
  std::size_t left = 1000000;
  while (left > 0) {
    const std::size_t n = std::min(left, chunk.size());
    h.update(chunk.data(), n);
    left -= n;
  }
  EXPECT_EQ(to_hex(h.finish()), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(HmacSha256, Rfc4231Vectors) {
  // Test case 1.
  EXPECT_EQ(hmac_sha256_hex(std::string(20, '\x0b'), "Hi There"),
            "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  // Test case 2.
  EXPECT_EQ(hmac_sha256_hex("Jefe", "what do ya want for nothing?"),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  // Test case 6: key longer than the block size.
  EXPECT_EQ(hmac_sha256_hex(std::string(131, '\xaa'),
                            "Test Using Larger Than Block-Size Key - Hash Key First"),
            "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
}

TEST(Crypto, ConstantTimeEqualAndRandom) {
  EXPECT_TRUE(constant_time_equal("abc", "abc"));
  EXPECT_FALSE(constant_time_equal("abc", "abd"));
  EXPECT_FALSE(constant_time_equal("abc", "ab"));
  const auto a = random_hex(32), b = random_hex(32);
  EXPECT_EQ(a.size(), 64u);
  EXPECT_NE(a, b);
}

TEST(Crypto, ConstantTimeEqualLengthsAndPositions) {
  const std::string mac = sha256_hex("message");  // 64 hex digits
  EXPECT_TRUE(constant_time_equal(mac, std::string(mac)));
  EXPECT_TRUE(constant_time_equal("", ""));
  EXPECT_TRUE(constant_time_equal(std::string_view{}, ""));
  // Different lengths: unequal, a prefix included.
  EXPECT_FALSE(constant_time_equal(mac, mac.substr(0, 63)));
  EXPECT_FALSE(constant_time_equal(mac.substr(0, 63), mac));
  EXPECT_FALSE(constant_time_equal(mac, mac + "0"));
  EXPECT_FALSE(constant_time_equal("", "a"));
  // Same length, differing in the first or the last byte only.
  std::string first = mac, last = mac;
  first.front() = first.front() == '0' ? '1' : '0';
  last.back() = last.back() == '0' ? '1' : '0';
  EXPECT_FALSE(constant_time_equal(mac, first));
  EXPECT_FALSE(constant_time_equal(mac, last));
  // Bytes past a NUL count.
  EXPECT_FALSE(constant_time_equal(std::string("a\0b", 3), std::string("a\0c", 3)));
  EXPECT_TRUE(constant_time_equal(std::string("a\0b", 3), std::string("a\0b", 3)));
}

TEST(HmacSha256, EmptyKeyAndMessage) {
  // A default std::string_view has a null data(), which OpenSSL's HMAC()
  // rejects as a key; the empty key is still a key.
  EXPECT_EQ(hmac_sha256_hex(std::string_view{}, std::string_view{}),
            "b613679a0814d9ec772f95d778c35fc5ff1697c493715653c6c712144292c5ad");
  EXPECT_EQ(hmac_sha256_hex("", ""), hmac_sha256_hex(std::string_view{}, std::string_view{}));
  EXPECT_EQ(sha256_hex(std::string_view{}), sha256_hex(""));
}

TEST(Sha256, CopyMoveAndReuse) {
  Sha256 a;
  a.update("ab");
  Sha256 b = a;  // copies the state hashed so far
  a.update("c");
  b.update("d");
  EXPECT_EQ(to_hex(a.finish()), sha256_hex("abc"));
  EXPECT_EQ(to_hex(b.finish()), sha256_hex("abd"));
  // finish() starts a new digest.
  a.update("abc");
  EXPECT_EQ(to_hex(a.finish()), sha256_hex("abc"));
  a.update("x");
  a.reset();
  EXPECT_EQ(to_hex(a.finish()), sha256_hex(""));
  // Assignment copies; a moved-from object starts afresh.
  b.update("ab");
  a = b;
  a.update("c");
  EXPECT_EQ(to_hex(a.finish()), sha256_hex("abc"));
  Sha256 c = std::move(b);
  c.update("c");
  EXPECT_EQ(to_hex(c.finish()), sha256_hex("abc"));
  b.update("abc");  // NOLINT(bugprone-use-after-move): defined, a new digest
  EXPECT_EQ(to_hex(b.finish()), sha256_hex("abc"));
}

TEST(Crypto, RandomHexSizes) {
  EXPECT_EQ(random_hex(0), "");
  const std::string r = random_hex(1000);
  EXPECT_EQ(r.size(), 2000u);
  EXPECT_EQ(r.find_first_not_of("0123456789abcdef"), std::string::npos);
}
