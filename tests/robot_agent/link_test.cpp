// The partner link's wire format.
#include "icart/robot_agent/link.hpp"

#include <gtest/gtest.h>

using namespace icart::robot_agent;

TEST(LinkMessage, RoundTripsAndRejectsForeignDatagrams) {
  LinkMessage m;
  m.kind = LinkKind::kDxFr;
  m.seq = 77;
  m.tick = 123456;
  m.dx_fr = icart::control::Vec3(0.5, -0.25, 0.125);
  m.cause = StopCause::kForceLimit;
  std::uint8_t buf[kLinkDatagramSize];
  encodeLink(m, buf);
  LinkMessage back;
  ASSERT_TRUE(decodeLink(buf, sizeof buf, back));
  EXPECT_EQ(back.seq, 77u);
  EXPECT_EQ(back.tick, 123456u);
  EXPECT_EQ(back.dx_fr, m.dx_fr);
  EXPECT_EQ(back.cause, StopCause::kForceLimit);
  EXPECT_FALSE(decodeLink(buf, sizeof buf - 1, back));
  buf[0] ^= 0xff;
  EXPECT_FALSE(decodeLink(buf, sizeof buf, back));
}

TEST(LinkMessage, TravelsOverLoopbackAndDropsOnRequest) {
  PartnerLink a("127.0.0.1", 0), b("127.0.0.1", 0, 1.0, 7);
  a.setPeer("127.0.0.1", b.port());
  LinkMessage m;
  m.seq = 1;
  ASSERT_TRUE(a.send(m));
  LinkMessage got;
  bool received = false;
  for (int i = 0; i < 1000 && !received; ++i) received = b.receive(got);
  ASSERT_TRUE(received);
  EXPECT_EQ(got.seq, 1u);
  // b learned a's address from the datagram; with drop = 1 nothing leaves b.
  EXPECT_TRUE(b.send(m));
  EXPECT_EQ(b.dropped(), 1u);
  EXPECT_FALSE(a.receive(got));
}
