// A robot's message about a job is taken only from the job's leader or
// follower, on its current session, about the step it was sent: forged
// messages from another robot, or about another step, change nothing, and
// /metrics counts them. Real server, real planner, test robots.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <chrono>
#include <regex>
#include <string>
#include <thread>

#include "test_robot.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {

class RobotAuthorisation : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto db = dir.path / "garage.db";
    for (const char* id : {"R1", "R2", "R3", "R4"}) add_robot(db, id, secret(id), dir.path);
    op = make_token(db, "operator");
    // The forger is a bare protocol client without heartbeats: a long timeout
    // keeps it connected; the test robots beat every 100 ms anyway.
    srv = std::make_unique<ServerProc>(
        dir.path, std::vector<std::string>{"--heartbeat-interval-ms", "100", "--heartbeat-timeout-ms", "30000",
                                           "--dispatch-early"});
  }
  static std::string secret(const std::string& id) { return id + "-secret-0123456789"; }

  /// R3, of the other pair than R1 and R2, connected and idle at its home.
  std::unique_ptr<RobotClient> forger() {
    auto c = std::make_unique<RobotClient>(srv->robots());
    auto res = c->authenticate("R3", secret("R3"));
    if (!res || !res->ok) throw std::runtime_error("R3 auth failed");
    const json home = robot_poses(srv->http(), op)["R3"];
    c->send(rp::StateReport{{home["x"], home["y"], home["theta"]}, rp::RobotMode::idle, false, 0, ""});
    return c;
  }
  std::int64_t submit_park(const std::string& plate) {
    const auto r = http(srv->http(), "POST", "/api/v1/jobs", op,
                        R"({"kind":"park","plate":")" + plate +
                            R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})");
    EXPECT_EQ(r.status, 201) << r.body;
    return json::parse(r.body)["id"].get<std::int64_t>();
  }
  json job(std::int64_t id) {
    return json::parse(http(srv->http(), "GET", "/api/v1/jobs/" + std::to_string(id), op).body);
  }
  json wait_state(std::int64_t id, const std::string& state, std::chrono::seconds t = 30s) {
    const auto deadline = std::chrono::steady_clock::now() + t;
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = job(id);
      if (j["state"] == state) return j;
      std::this_thread::sleep_for(30ms);
    }
    ADD_FAILURE() << "job " << id << " never " << state << ": " << j.dump();
    return j;
  }
  /// icart_robot_messages_refused_total for `reason`.
  long refused(const std::string& reason) {
    const std::string body = http(srv->http(), "GET", "/metrics", "").body;
    std::smatch m;
    const std::regex re("icart_robot_messages_refused_total\\{reason=\"" + reason + "\"\\} ([0-9]+)");
    return std::regex_search(body, m, re) ? std::stol(m[1]) : -1;
  }
  /// The server has handled the messages sent so far once it counted `n`
  /// refusals of `reason` (they are handled in order on one strand).
  void wait_refused(const std::string& reason, long n) {
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (refused(reason) < n && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(20ms);
    ASSERT_EQ(refused(reason), n) << reason;
  }

  TempDir dir;
  std::string op;
  std::unique_ptr<ServerProc> srv;
};

TEST_F(RobotAuthorisation, ForgedMessagesAboutAQueuedJobChangeNothing) {
  auto r3 = forger();
  // R4 is not connected: no pair is complete, the park stays queued.
  const std::int64_t id = submit_park("FORGE-1");
  const json before = job(id);
  ASSERT_EQ(before["state"], "queued");
  const std::string slots_before = http(srv->http(), "GET", "/api/v1/slots", op).body;
  const std::string vehicle_before = http(srv->http(), "GET", "/api/v1/vehicles/FORGE-1", op).body;

  r3->send(rp::Stopped{id, "forged"});
  r3->send(rp::StepFailed{id, "", "forged"});
  // Nine completions once took a queued job through every state to done.
  for (int i = 0; i < 9; ++i) r3->send(rp::StepCompleted{id, "", -1.0});
  wait_refused("not_assigned", 11);

  EXPECT_EQ(job(id), before);
  EXPECT_EQ(http(srv->http(), "GET", "/api/v1/slots", op).body, slots_before);
  EXPECT_EQ(http(srv->http(), "GET", "/api/v1/vehicles/FORGE-1", op).body, vehicle_before);
  // The engine still answers, and the job is still the operator's to cancel.
  const auto c = http(srv->http(), "POST", "/api/v1/jobs/" + std::to_string(id) + "/cancel", op);
  EXPECT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(json::parse(c.body)["state"], "cancelled");
}

TEST_F(RobotAuthorisation, ARobotOfAnotherPairCannotDriveAJobUnderWay) {
  const json homes = robot_poses(srv->http(), op);
  auto r1 = fake_robot(srv->robots(), "R1", homes, false);
  auto r2 = fake_robot(srv->robots(), "R2", homes, false);
  r1->hold = r2->hold = "transport";
  auto r3 = forger();
  const std::int64_t id = submit_park("FORGE-2");
  const json before = wait_state(id, "transporting");
  const std::string step = std::to_string(id) + ":transport";  // step ids are no secret

  r3->send(rp::StepProgress{id, step, 0.9});
  r3->send(rp::StepCompleted{id, step, -1.0});
  r3->send(rp::StepFailed{id, step, "forged"});
  r3->send(rp::Stopped{id, "forged"});
  wait_refused("not_assigned", 4);
  EXPECT_EQ(job(id), before);
}

TEST_F(RobotAuthorisation, APairRobotIsHeldToTheStepItWasSent) {
  const json homes = robot_poses(srv->http(), op);
  auto r1 = fake_robot(srv->robots(), "R1", homes, false);
  auto r2 = fake_robot(srv->robots(), "R2", homes, false);
  r1->hold = r2->hold = "transport";
  const std::int64_t id = submit_park("FORGE-3");
  const json before = wait_state(id, "transporting");
  const std::string step = std::to_string(id) + ":transport";

  // A step it was not sent (yet), and none.
  r1->send(rp::StepCompleted{id, std::to_string(id) + ":lower", -1.0});
  r1->send(rp::StepCompleted{id, "", -1.0});
  wait_refused("wrong_step", 2);
  EXPECT_EQ(job(id), before);

  // Its own step, twice: the second is refused, and the job waits for R2.
  r1->send(rp::StepCompleted{id, step, -1.0});
  r1->send(rp::StepCompleted{id, step, -1.0});
  wait_refused("wrong_step", 3);
  EXPECT_EQ(job(id)["state"], "transporting");

  // R2's completion is the one that moves the job on, to its end.
  r2->send(rp::StepCompleted{id, step, -1.0});
  const json done = wait_state(id, "done");
  EXPECT_EQ(done["state"], "done") << done.dump();
}

TEST_F(RobotAuthorisation, AnIdThatCouldForgeALogLineIsRefusedAtHello) {
  RobotClient c(srv->robots());
  c.send(rp::Hello{"R1\n[info] robot R9 authenticated", rp::kProtocolVersion, "127.0.0.1:0"});
  EXPECT_TRUE(c.wait_closed(5s));
  EXPECT_EQ(http(srv->http(), "GET", "/healthz").status, 200);
}

TEST_F(RobotAuthorisation, RobotAddWritesANewSecretFileForItsOwnerOnly) {
  const auto file = dir.path / "R9.secret";
  auto [rc, text] = run({server_bin(), "robot", "add", "--id", "R9", "--db", srv->db().string(), "--secret-file",
                         file.string()});
  ASSERT_EQ(rc, 0) << text;
  struct stat st {};
  ASSERT_EQ(::stat(file.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);

  auto [bad, out] = run({server_bin(), "robot", "add", "--id", "R 9", "--db", srv->db().string(), "--secret-file",
                         (dir.path / "bad.secret").string()});
  EXPECT_NE(bad, 0) << out;
  EXPECT_FALSE(fs::exists(dir.path / "bad.secret"));
}

}  // namespace
