#include "icart/api/framing.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace icart::api;
using S = FrameDecoder::Status;

TEST(Framing, RoundTripsSeveralFramesFedByteByByte) {
  const std::string wire = encode_frame("{\"a\":1}") + encode_frame("") + encode_frame("xyz");
  FrameDecoder d;
  std::vector<std::string> got;
  std::string p;
  for (char c : wire) {
    d.feed(&c, 1);
    while (d.next(p) == S::frame) got.push_back(p);
  }
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0], "{\"a\":1}");
  EXPECT_EQ(got[1], "");
  EXPECT_EQ(got[2], "xyz");
  EXPECT_EQ(d.buffered(), 0u);
}

TEST(Framing, HeaderLayoutIsBigEndianWithVersion) {
  const std::string f = encode_frame(std::string(258, 'x'));
  ASSERT_EQ(f.size(), 8u + 258u);
  EXPECT_EQ(f[0], 'I');
  EXPECT_EQ(f[1], 'C');
  EXPECT_EQ(f[2], 1);
  EXPECT_EQ(static_cast<unsigned char>(f[6]), 1);
  EXPECT_EQ(static_cast<unsigned char>(f[7]), 2);
}

TEST(Framing, RejectsBadMagicAtFirstByteAndStaysFailed) {
  FrameDecoder d;
  d.feed("GET / HTTP/1.1\r\n");
  std::string p;
  EXPECT_EQ(d.next(p), S::bad_magic);
  d.feed(encode_frame("ok"));
  EXPECT_EQ(d.next(p), S::bad_magic);
  EXPECT_TRUE(d.failed());
}

TEST(Framing, RejectsUnknownVersion) {
  std::string f = encode_frame("x");
  f[2] = 9;
  FrameDecoder d;
  d.feed(f);
  std::string p;
  EXPECT_EQ(d.next(p), S::bad_version);
}

TEST(Framing, RejectsOversizeBeforeBufferingPayload) {
  FrameDecoder d(1024);
  const std::string big = encode_frame(std::string(1025, 'x'));
  d.feed(big.data(), kFrameHeaderSize);  // header only
  std::string p;
  EXPECT_EQ(d.next(p), S::too_large);
  // A 4 GiB claim is refused the same way.
  FrameDecoder d2;
  d2.feed(std::string("IC\x01\x00\xff\xff\xff\xff", 8));
  EXPECT_EQ(d2.next(p), S::too_large);
}

TEST(Framing, RandomGarbageNeverCrashes) {
  std::mt19937 rng(42);
  for (int round = 0; round < 2000; ++round) {
    FrameDecoder d(4096);
    std::string junk(rng() % 64, '\0');
    for (auto& c : junk) c = static_cast<char>(rng());
    if (round % 2) junk = encode_frame("hello").substr(0, rng() % 13) + junk;
    d.feed(junk);
    std::string p;
    for (int i = 0; i < 10 && d.next(p) == S::frame; ++i) {
    }
  }
  SUCCEED();
}
