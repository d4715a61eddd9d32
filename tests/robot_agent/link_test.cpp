// The partner link's wire format and the hardware protocol's frames.
#include "icart/robot_agent/link.hpp"
#include "icart/sim/hw_protocol.hpp"

#include <gtest/gtest.h>

using namespace icart::robot_agent;
namespace hw = icart::sim::hw;

TEST(LinkMessage, RoundTripsAndRejectsForeignDatagrams) {
  LinkMessage m;
  m.kind = LinkKind::kDxFr;
  m.seq = 77;
  m.tick = 123456;
  m.dx_fr = icart::control::Vec3(0.5, -0.25, 0.125);
  m.cause = hw::StopCause::kForceLimit;
  std::uint8_t buf[kLinkDatagramSize];
  encodeLink(m, buf);
  LinkMessage back;
  ASSERT_TRUE(decodeLink(buf, sizeof buf, back));
  EXPECT_EQ(back.seq, 77u);
  EXPECT_EQ(back.tick, 123456u);
  EXPECT_EQ(back.dx_fr, m.dx_fr);
  EXPECT_EQ(back.cause, hw::StopCause::kForceLimit);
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

TEST(HwProtocol, FramesRoundTripThroughPartialReads) {
  hw::Sensor s;
  s.tick = 42;
  s.t = 0.042;
  s.steer = {0.1, -0.2};
  s.wheel_rate = {1.5, 2.5};
  s.wrench = {3.0, 4.0, 5.0};
  s.flags = hw::kFlagLifted;
  hw::Command c;
  c.tick = 42;
  c.steer = {1.0, 2.0};
  c.lift = hw::Lift::kUp;
  c.cause = 3;
  c.dx_fr = {7, 8, 9};
  hw::Buffer b1, b2;
  const std::size_t n1 = hw::encode(s, b1), n2 = hw::encode(c, b2);
  std::vector<std::uint8_t> stream(b1.begin(), b1.begin() + static_cast<long>(n1));
  stream.insert(stream.end(), b2.begin(), b2.begin() + static_cast<long>(n2));
  hw::FrameReader r;
  hw::Frame f;
  int frames = 0;
  for (std::uint8_t byte : stream) {  // one byte at a time
    ASSERT_EQ(r.feed(&byte, 1), 1u);
    const auto st = r.next(f);
    if (st == hw::FrameReader::Status::kFrame) {
      ++frames;
      if (frames == 1) {
        EXPECT_EQ(f.type, hw::MsgType::kSensor);
        EXPECT_EQ(f.sensor.tick, 42u);
        EXPECT_EQ(f.sensor.wrench[2], 5.0);
        EXPECT_EQ(f.sensor.flags, hw::kFlagLifted);
      } else {
        EXPECT_EQ(f.type, hw::MsgType::kCommand);
        EXPECT_EQ(f.command.lift, hw::Lift::kUp);
        EXPECT_EQ(f.command.cause, 3);
        EXPECT_EQ(f.command.dx_fr[2], 9.0);
      }
    } else {
      ASSERT_EQ(st, hw::FrameReader::Status::kNeedMore);
    }
  }
  EXPECT_EQ(frames, 2);
}

TEST(HwProtocol, RejectsBadHeadersForGood) {
  hw::Sensor s;
  hw::Buffer b;
  const std::size_t n = hw::encode(s, b);
  auto expect = [&](std::size_t byte, std::uint8_t value, hw::FrameReader::Status want) {
    hw::Buffer c = b;
    c[byte] = value;
    hw::FrameReader r;
    r.feed(c.data(), n);
    hw::Frame f;
    EXPECT_EQ(r.next(f), want);
    EXPECT_TRUE(r.failed());
    r.feed(b.data(), n);  // a good frame after the error does not resynchronise
    EXPECT_EQ(r.next(f), want);
  };
  expect(0, 'X', hw::FrameReader::Status::kBadMagic);
  expect(4, 9, hw::FrameReader::Status::kBadVersion);
  expect(6, 99, hw::FrameReader::Status::kBadType);
  expect(8, 200, hw::FrameReader::Status::kBadLength);
}
