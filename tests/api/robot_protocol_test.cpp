#include "icart/api/robot_protocol.hpp"

#include <gtest/gtest.h>

#include "icart/api/crypto.hpp"

using namespace icart::api;
using namespace icart::api::robot;

TEST(RobotProtocol, EveryMessageRoundTrips) {
  StepAssign sa;
  sa.job_id = 3;
  sa.step_id = "3:approach:R1";
  sa.kind = StepKind::ret;
  sa.role = Role::follower;
  sa.trajectory = {{0, 1, 2, 0.1, 0, 0, 0}, {0.5, 1.5, 2, 0.1, 1, 0, 0}};
  sa.dock_offset = {0.2, -1.5, 0};
  StepAssign with_car = sa;
  with_car.kind = StepKind::transport;
  with_car.car = {4.6, 1.8, 1500.0};
  const std::vector<Message> all = {
      with_car,
      Hello{"R1", kProtocolVersion, "127.0.0.1:7000"},
      Challenge{"00ff"},
      AuthResponse{"abcd"},
      AuthResult{true, "", 250, 1000},
      Heartbeat{9},
      Heartbeat{10, 12.5},
      HeartbeatAck{9},
      StateReport{{1, 2, 3}, RobotMode::busy, true, 3, "3:lift"},
      StateReport{{1, 2, 3}, RobotMode::idle, false, 0, "", 40.25},
      RoleAssign{3, Role::leader, "R2", "127.0.0.1:7001"},
      sa,
      StepProgress{3, "x", 0.25},
      StepCompleted{3, "x"},
      StepFailed{3, "x", "blocked"},
      Stop{3, "cancel"},
      Stopped{3, "force_limit"},
  };
  for (const auto& m : all) {
    const std::string wire = encode(m);
    auto back = decode(wire);
    ASSERT_TRUE(back.ok()) << wire << ": " << back.error.message;
    EXPECT_EQ(back.value->index(), m.index());
    EXPECT_EQ(encode(*back.value), wire);
  }
  auto back = decode(encode(sa));
  const auto& s = std::get<StepAssign>(*back.value);
  EXPECT_EQ(s.kind, StepKind::ret);
  ASSERT_EQ(s.trajectory.size(), 2u);
  EXPECT_DOUBLE_EQ(s.trajectory[1].x, 1.5);
  EXPECT_DOUBLE_EQ(s.trajectory[1].vx, 1.0);
  EXPECT_DOUBLE_EQ(s.dock_offset.y, -1.5);
  // The short [t, x, y, theta] form is accepted with zero velocity.
  auto short_form = decode(R"({"type":"step_assign","job_id":1,"step_id":"a","kind":"approach","role":"leader","trajectory":[[0,1,2,3]]})");
  ASSERT_TRUE(short_form.ok());
  EXPECT_DOUBLE_EQ(std::get<StepAssign>(*short_form.value).trajectory[0].theta, 3);
}

// A step names its car (size and mass) so that the robots can set their gains.
TEST(RobotProtocol, AStepsCarRoundTripsAndIsValidated) {
  StepAssign sa;
  sa.job_id = 4;
  sa.step_id = "4:transport";
  sa.kind = StepKind::transport;
  sa.car = {4.6, 1.8, 1500.0};
  auto back = decode(encode(sa));
  ASSERT_TRUE(back.ok()) << back.error.message;
  const auto& s = std::get<StepAssign>(*back.value);
  EXPECT_DOUBLE_EQ(s.car.length_m, 4.6);
  EXPECT_DOUBLE_EQ(s.car.width_m, 1.8);
  EXPECT_DOUBLE_EQ(s.car.mass_kg, 1500.0);
  const std::string head = R"({"type":"step_assign","job_id":1,"step_id":"a","kind":"lift","role":"leader","trajectory":[],"car":)";
  EXPECT_EQ(decode(head + R"({"length_m":4.6,"width_m":1.8,"mass_kg":100}})").error.field, "car.mass_kg");
  EXPECT_EQ(decode(head + R"({"length_m":4.6,"width_m":1.8}})").error.field, "car.mass_kg");
  EXPECT_EQ(decode(head + R"({"length_m":40,"width_m":1.8,"mass_kg":1500}})").error.field, "car");
  EXPECT_EQ(decode(head + R"({"length_m":4.6,"width_m":1.8,"mass_kg":1500,"colour":1}})").error.code, "unknown_field");
}

TEST(RobotProtocol, RejectsMalformedMessages) {
  EXPECT_EQ(decode(R"({"type":"warp"})").error.field, "type");
  EXPECT_EQ(decode(R"({"type":"heartbeat","seq":"1"})").error.code, "wrong_type");
  EXPECT_EQ(decode(R"({"type":"heartbeat","seq":1,"x":2})").error.code, "unknown_field");
  EXPECT_EQ(decode(R"({"type":"step_progress","job_id":1,"step_id":"a","fraction":2})").error.field,
            "fraction");
  EXPECT_FALSE(decode(R"({"type":"step_assign","job_id":1,"step_id":"a","kind":"lift","role":"leader","trajectory":[[1,2,3]]})").ok());
  EXPECT_FALSE(decode(R"({"type":"step_assign","job_id":1,"step_id":"a","kind":"lift","role":"leader","trajectory":[[1,0,0,0],[0,0,0,0]]})").ok());
  EXPECT_FALSE(decode("not json").ok());
  EXPECT_FALSE(decode("[]").ok());
}

TEST(RobotProtocol, TelemetryRoundTripsAndIsValidated) {
  Telemetry t;
  t.job_id = 7;
  t.step_id = "7:transport";
  t.role = Role::follower;
  t.samples = {{10.0, 1.5, -2.0, 0.25, 3.0, 4.0, 0.5}, {10.05, 1.6, -2.1, 0.2, 3.01, 4.0, 0.5}};
  const std::string wire = encode(Message{t});
  auto back = decode(wire);
  ASSERT_TRUE(back.ok()) << wire << ": " << back.error.message;
  EXPECT_EQ(type_name(*back.value), "telemetry");
  const auto& b = std::get<Telemetry>(*back.value);
  EXPECT_EQ(b.job_id, 7);
  EXPECT_EQ(b.role, Role::follower);
  ASSERT_EQ(b.samples.size(), 2u);
  EXPECT_DOUBLE_EQ(b.samples[1].clock_s, 10.05);
  EXPECT_DOUBLE_EQ(b.samples[0].mz, 0.25);
  EXPECT_DOUBLE_EQ(b.samples[1].x, 3.01);
  EXPECT_EQ(encode(*back.value), wire);
  const char* head = R"({"type":"telemetry","job_id":1,"step_id":"1:transport","role":"leader","samples":)";
  EXPECT_TRUE(decode(std::string(head) + "[]}").ok());
  EXPECT_EQ(decode(std::string(head) + "[[1,2,3]]}").error.field, "samples[0]");          // 7 numbers
  EXPECT_EQ(decode(std::string(head) + "[[2,0,0,0,0,0,0],[1,0,0,0,0,0,0]]}").error.field,  // clock goes back
            "samples[1]");
  EXPECT_EQ(decode(std::string(head) + "[[-1,0,0,0,0,0,0]]}").error.code, "invalid_value");
  EXPECT_EQ(decode(std::string(head) + "[[1,0,0,0,0,0,\"x\"]]}").error.code, "wrong_type");
  EXPECT_EQ(decode(R"({"type":"telemetry","job_id":1,"step_id":"a","role":"pilot","samples":[]})").error.field, "role");
  std::string many = head;
  many += "[";
  for (std::size_t i = 0; i <= kMaxTelemetrySamples; ++i) many += (i ? ",[" : "[") + std::to_string(i) + ",0,0,0,0,0,0]";
  many += "]}";
  EXPECT_EQ(decode(many).error.field, "samples");
}

TEST(RobotProtocol, ChallengeMacBindsSecretRobotAndNonce) {
  const std::string mac = challenge_mac("s3cret", "R1", "abcd");
  EXPECT_EQ(mac, hmac_sha256_hex("s3cret", "icart-robot-auth-v1|R1|abcd"));
  EXPECT_NE(mac, challenge_mac("s3cret", "R2", "abcd"));
  EXPECT_NE(mac, challenge_mac("s3cret", "R1", "abce"));
  EXPECT_NE(mac, challenge_mac("other", "R1", "abcd"));
  EXPECT_EQ(mac.find("s3cret"), std::string::npos);
}
