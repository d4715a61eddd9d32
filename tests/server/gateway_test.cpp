// The robot gateway: challenge-response auth, heartbeats, dead robots,
// protocol errors; against a real server process.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "robot_client.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {
const std::string kSecret = "r1-secret-0123456789abcdef";

class Gateway : public ::testing::Test {
 protected:
  void SetUp() override {
    add_robot(dir.path / "garage.db", "R1", kSecret, dir.path);
    viewer = make_token(dir.path / "garage.db", "viewer");
    srv = std::make_unique<ServerProc>(dir.path, std::vector<std::string>{
                                                     "--heartbeat-interval-ms", "100", "--heartbeat-timeout-ms", "400"});
  }
  json robot(const std::string& id) {
    auto r = json::parse(http(srv->http(), "GET", "/api/v1/robots", viewer).body);
    for (const auto& x : r["robots"]) {
      if (x["id"] == id) return x;
    }
    return {};
  }
  bool wait_status(const std::string& id, const std::string& status, std::chrono::milliseconds t = 3s) {
    const auto deadline = std::chrono::steady_clock::now() + t;
    while (std::chrono::steady_clock::now() < deadline) {
      if (robot(id)["status"] == status) return true;
      std::this_thread::sleep_for(30ms);
    }
    return false;
  }
  TempDir dir;
  std::string viewer;
  std::unique_ptr<ServerProc> srv;
};

TEST_F(Gateway, RobotAuthenticatesByChallengeResponseAndReportsState) {
  RobotClient rc(srv->robots());
  auto res = rc.authenticate("R1", kSecret);
  ASSERT_TRUE(res);
  EXPECT_TRUE(res->ok) << res->reason;
  EXPECT_EQ(res->heartbeat_interval_ms, 100);
  EXPECT_EQ(res->heartbeat_timeout_ms, 400);
  // Until it says it is idle the server will not give it work.
  EXPECT_TRUE(wait_status("R1", "stopped"));
  rc.send(rp::StateReport{{3.5, 2.0, 0.5}, rp::RobotMode::idle, false, 0, ""});
  rc.send(rp::Heartbeat{7});
  auto ack = rc.expect<rp::HeartbeatAck>();
  ASSERT_TRUE(ack);
  EXPECT_EQ(ack->seq, 7);
  ASSERT_TRUE(wait_status("R1", "idle"));
  EXPECT_DOUBLE_EQ(robot("R1")["pose"]["x"].get<double>(), 3.5);
}

TEST_F(Gateway, WrongSecretOrUnknownRobotIsRefused) {
  {
    RobotClient rc(srv->robots());
    auto res = rc.authenticate("R1", "not-the-secret-at-all");
    ASSERT_TRUE(res);
    EXPECT_FALSE(res->ok);
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  {
    RobotClient rc(srv->robots());
    auto res = rc.authenticate("R9", kSecret);
    ASSERT_TRUE(res);
    EXPECT_FALSE(res->ok);
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  {  // A replayed MAC for another nonce fails too.
    RobotClient rc(srv->robots());
    rc.send(rp::Hello{"R1", rp::kProtocolVersion, ""});
    auto ch = rc.expect<rp::Challenge>();
    ASSERT_TRUE(ch);
    rc.send(rp::AuthResponse{rp::challenge_mac(kSecret, "R1", "00112233")});
    auto res = rc.expect<rp::AuthResult>();
    ASSERT_TRUE(res);
    EXPECT_FALSE(res->ok);
  }
  EXPECT_EQ(robot("R1")["status"], "offline");
  auto m = http(srv->http(), "GET", "/metrics").body;
  EXPECT_NE(m.find("icart_robot_auth_failures_total 3"), std::string::npos) << m;
}

TEST_F(Gateway, SilentRobotIsDeclaredDead) {
  RobotClient rc(srv->robots());
  auto res = rc.authenticate("R1", kSecret);
  ASSERT_TRUE(res && res->ok);
  rc.send(rp::StateReport{{1, 1, 0}, rp::RobotMode::idle, false, 0, ""});
  ASSERT_TRUE(wait_status("R1", "idle"));
  // Stop sending anything: after 400 ms the server gives up on it.
  EXPECT_TRUE(rc.wait_closed(3s));
  EXPECT_TRUE(wait_status("R1", "dead"));
}

TEST_F(Gateway, HeartbeatsKeepARobotAlive) {
  RobotClient rc(srv->robots());
  auto res = rc.authenticate("R1", kSecret);
  ASSERT_TRUE(res && res->ok);
  for (int i = 0; i < 12; ++i) {  // 1.2 s, three times the timeout
    rc.send(rp::Heartbeat{i});
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_NE(robot("R1")["status"], "dead");
  EXPECT_FALSE(rc.wait_closed(100ms));
}

TEST_F(Gateway, ProtocolErrorsCloseTheSession) {
  {
    RobotClient rc(srv->robots());
    rc.send_raw("GET / HTTP/1.1\r\n\r\n");
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  {
    RobotClient rc(srv->robots());
    rc.send_raw(std::string("IC\x01\x00\x7f\xff\xff\xff", 8));  // 2 GiB claimed
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  {  // Work messages before authenticating are refused.
    RobotClient rc(srv->robots());
    rc.send(rp::StepCompleted{1, "1:approach"});
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  {  // A robot may not send server messages.
    RobotClient rc(srv->robots());
    ASSERT_TRUE(rc.authenticate("R1", kSecret)->ok);
    rc.send(rp::Stop{0, "mischief"});
    EXPECT_TRUE(rc.wait_closed(2s));
  }
  EXPECT_EQ(http(srv->http(), "GET", "/healthz").status, 200);
}
TEST_F(Gateway, ANewSessionReplacesTheOldOneForTheSameRobot) {
  // These clients send no heartbeats of their own: with the fixture's 400 ms
  // timeout a loaded machine (a slow close of the first session) had the
  // second declared dead before its state report was seen.
  srv.reset();
  srv = std::make_unique<ServerProc>(dir.path, std::vector<std::string>{"--heartbeat-interval-ms", "100",
                                                                          "--heartbeat-timeout-ms", "10000"});
  auto first = std::make_unique<RobotClient>(srv->robots());
  ASSERT_TRUE(first->authenticate("R1", kSecret)->ok);
  RobotClient second(srv->robots());
  ASSERT_TRUE(second.authenticate("R1", kSecret)->ok);
  // (Generous waits: in ctest -j2 on a loaded machine the server took more
  // than 2 s for this; they only guard against a hang.)
  EXPECT_TRUE(first->wait_closed(10s));  // the server drops the old session
  second.send(rp::StateReport{{2, 2, 0}, rp::RobotMode::idle, false, 0, ""});
  ASSERT_TRUE(wait_status("R1", "idle", 10s));
  first.reset();
  std::this_thread::sleep_for(200ms);
  second.send(rp::Heartbeat{1});
  ASSERT_TRUE(second.expect<rp::HeartbeatAck>());
  EXPECT_EQ(robot("R1")["status"], "idle");  // the old session's end changed nothing
  const std::string metrics = http(srv->http(), "GET", "/metrics").body;
  EXPECT_NE(metrics.find("\nicart_robots_connected 1\n"), std::string::npos) << "one robot, one session";
}
}  // namespace
