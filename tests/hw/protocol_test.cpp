// The hardware protocol's frames, and the names it gives the agent's codes.
#include "icart/hw/protocol.hpp"
#include "icart/robot_agent/state.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace hw = icart::hw;
namespace ra = icart::robot_agent;

TEST(HwProtocol, FramesRoundTripThroughPartialReads) {
  hw::Sensor s;
  s.tick = 42;
  s.t = 0.042;
  s.steer = {0.1, -0.2};
  s.wheel_rate = {1.5, 2.5};
  s.wrench = {3.0, 4.0, 5.0};
  s.flags = hw::kFlagLifted | hw::kFlagPoseFix;
  s.fix_pose = {10.5, -2.25, 0.75};
  s.fix_t = 0.041;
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
        EXPECT_EQ(f.sensor.flags, hw::kFlagLifted | hw::kFlagPoseFix);
        EXPECT_EQ(f.sensor.fix_pose[1], -2.25);
        EXPECT_EQ(f.sensor.fix_t, 0.041);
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

TEST(HwProtocol, NamesTheAgentsCodes) {
  EXPECT_EQ(ra::to_string(ra::AgentState::kHolding), "holding");
  EXPECT_EQ(ra::to_string(ra::StopCause::kNone), "none");
  EXPECT_EQ(ra::to_string(ra::StopCause::kHardwareLost), "hardware lost");
  EXPECT_EQ(hw::stop_cause_name(hw::kLastCause + 1), "?");
  EXPECT_EQ(hw::agent_state_name(200), "?");
}
