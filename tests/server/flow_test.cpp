// Whole jobs through a real server and the real planner, with test robots
// that speak the robot protocol and complete each step at once (they jump to
// the end of each trajectory). Checks the scheduler, the job state machine,
// slots and vehicles, cancel, a dead robot, and restart recovery.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <mutex>

#include "robot_client.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {

/// A test robot on its own thread. `hold` names a step kind it will not
/// complete ("" completes everything); `go_silent_on` a step kind on which
/// it stops sending anything (to be declared dead).
class TestRobot {
 public:
  TestRobot(unsigned short port, std::string id, std::string secret, json home, bool report_clock = false)
      : id_(std::move(id)), secret_(std::move(secret)), home_(std::move(home)), rc_(port),
        report_clock_(report_clock) {
    auto res = rc_.authenticate(id_, secret_);
    if (!res || !res->ok) throw std::runtime_error("robot auth failed");
    x_ = home_["x"];
    y_ = home_["y"];
    th_ = home_["theta"];
    report(rp::RobotMode::idle);
    thread_ = std::thread([this] { loop(); });
  }
  ~TestRobot() {
    stop_ = true;
    thread_.join();
  }
  std::string hold;
  std::string go_silent_on;

  std::vector<rp::StepAssign> steps() {
    std::lock_guard lk(mu_);
    return steps_;
  }
  std::vector<rp::Stop> stops() {
    std::lock_guard lk(mu_);
    return stops_;
  }
  std::vector<rp::RoleAssign> roles() {
    std::lock_guard lk(mu_);
    return roles_;
  }

 private:
  void report(rp::RobotMode mode, std::int64_t job = 0) {
    rc_.send(rp::StateReport{{x_, y_, th_}, mode, false, job, "", report_clock_ ? clock_ : -1.0});
  }
  void loop() {
    auto last_hb = std::chrono::steady_clock::now();
    bool silent = false;
    while (!stop_) {
      auto m = rc_.recv(30ms);
      if (!silent && std::chrono::steady_clock::now() - last_hb > 100ms) {
        clock_ += 0.1;  // simulated time also passes while idle
        rc_.send(rp::Heartbeat{++seq_, report_clock_ ? clock_ : -1.0});
        last_hb = std::chrono::steady_clock::now();
      }
      if (!m) continue;
      if (auto* s = std::get_if<rp::StepAssign>(&*m)) {
        {
          std::lock_guard lk(mu_);
          steps_.push_back(*s);
        }
        const std::string kind(rp::to_string(s->kind));
        if (kind == go_silent_on) silent = true;
        if (silent || kind == hold) continue;
        if (!s->trajectory.empty()) {
          x_ = s->trajectory.back().x;
          y_ = s->trajectory.back().y;
          th_ = s->trajectory.back().theta;
          clock_ += s->trajectory.back().t;  // the step took its planned (simulated) time
        }
        report(rp::RobotMode::busy, s->job_id);
        rc_.send(rp::StepProgress{s->job_id, s->step_id, 0.5});
        rc_.send(rp::StepCompleted{s->job_id, s->step_id});
      } else if (auto* st = std::get_if<rp::Stop>(&*m)) {
        std::lock_guard lk(mu_);
        stops_.push_back(*st);
      } else if (auto* r = std::get_if<rp::RoleAssign>(&*m)) {
        std::lock_guard lk(mu_);
        roles_.push_back(*r);
      }
      if (silent) continue;
    }
  }
  std::string id_, secret_;
  json home_;
  RobotClient rc_;
  double x_ = 0, y_ = 0, th_ = 0;
  bool report_clock_ = false;
  double clock_ = 0;
  std::int64_t seq_ = 0;
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::vector<rp::StepAssign> steps_;
  std::vector<rp::Stop> stops_;
  std::vector<rp::RoleAssign> roles_;
  std::thread thread_;
};

class Flow : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto db = dir.path / "garage.db";
    for (const char* id : {"R1", "R2", "R3", "R4"}) add_robot(db, id, secret(id), dir.path);
    op = make_token(db, "operator");
    start_server();
  }
  void start_server(std::vector<std::string> mode = {"--dispatch-early"}) {
    std::vector<std::string> args = {"--heartbeat-interval-ms", "100", "--heartbeat-timeout-ms", "500"};
    args.insert(args.end(), mode.begin(), mode.end());
    srv.reset();
    srv = std::make_unique<ServerProc>(dir.path, args);
  }
  static std::string secret(const std::string& id) { return id + "-secret-0123456789"; }
  json homes() {
    json out;
    const json all = json::parse(http(srv->http(), "GET", "/api/v1/robots", op).body);
    for (const auto& r : all["robots"]) {
      out[r["id"].get<std::string>()] = r["pose"];
    }
    return out;
  }
  std::unique_ptr<TestRobot> robot(const std::string& id, const json& h) {
    return std::make_unique<TestRobot>(srv->robots(), id, secret(id), h[id]);
  }
  json job(int64_t id) { return json::parse(http(srv->http(), "GET", "/api/v1/jobs/" + std::to_string(id), op).body); }
  json wait_state(int64_t id, const std::set<std::string>& states, std::chrono::seconds t = 30s) {
    const auto deadline = std::chrono::steady_clock::now() + t;
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = job(id);
      if (states.count(j["state"].get<std::string>())) return j;
      std::this_thread::sleep_for(30ms);
    }
    ADD_FAILURE() << "job " << id << " stuck in " << j.dump();
    return j;
  }
  int64_t submit(const std::string& body) {
    auto r = http(srv->http(), "POST", "/api/v1/jobs", op, body);
    EXPECT_EQ(r.status, 201) << r.body;
    return json::parse(r.body)["id"].get<int64_t>();
  }
  static std::string park(const std::string& plate, const std::string& slot = "") {
    return R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1")" +
           (slot.empty() ? "" : R"(,"slot":")" + slot + "\"") + "}";
  }
  TempDir dir;
  std::string op;
  std::unique_ptr<ServerProc> srv;
};

std::vector<std::string> states_of(const json& detail) {
  std::vector<std::string> s;
  for (const auto& e : detail["events"]) s.push_back(e["to"]);
  return s;
}

TEST_F(Flow, ParkThenRetrieve_GoesThroughEveryStateWithRealPlans) {
  const json h = homes();
  auto r1 = robot("R1", h);
  auto r2 = robot("R2", h);
  const int64_t id = submit(park("FLOW-1"));
  json j = wait_state(id, {"done", "failed"});
  ASSERT_EQ(j["state"], "done") << j.dump();
  const std::vector<std::string> course = {"queued", "planning", "approaching", "docking", "lifting",
                                           "transporting", "lowering", "returning", "done"};
  EXPECT_EQ(states_of(j), course);
  EXPECT_DOUBLE_EQ(j["progress"].get<double>(), 1.0);
  const std::string slot = j["slot"];
  ASSERT_FALSE(slot.empty());
  // The leader got the transport trajectory, the follower none; both got roles.
  const std::string leader = j["leader"];
  auto& L = leader == "R1" ? *r1 : *r2;
  auto& F = leader == "R1" ? *r2 : *r1;
  bool lead_transport = false, follow_transport = false;
  for (const auto& s : L.steps()) {
    if (s.kind == rp::StepKind::transport) lead_transport = !s.trajectory.empty() && s.role == rp::Role::leader;
  }
  for (const auto& s : F.steps()) {
    if (s.kind == rp::StepKind::transport) follow_transport = s.trajectory.empty() && s.role == rp::Role::follower;
    if (s.kind == rp::StepKind::approach) {
      EXPECT_FALSE(s.trajectory.empty());
    }
  }
  EXPECT_TRUE(lead_transport);
  EXPECT_TRUE(follow_transport);
  ASSERT_FALSE(F.roles().empty());
  EXPECT_EQ(F.roles()[0].partner_id, leader);
  // The slot is occupied by the car, the car is parked there.
  auto v = json::parse(http(srv->http(), "GET", "/api/v1/vehicles/FLOW-1", op).body);
  EXPECT_EQ(v["state"], "parked");
  EXPECT_EQ(v["slot"], slot);
  bool occupied = false;
  const json slots = json::parse(http(srv->http(), "GET", "/api/v1/slots", op).body);
  for (const auto& s : slots["slots"]) {
    if (s["id"] == slot) occupied = s["state"] == "occupied" && s["plate"] == "FLOW-1";
  }
  EXPECT_TRUE(occupied);

  const int64_t rid = submit(R"({"kind":"retrieve","plate":"FLOW-1","exit_bay":"OUT1"})");
  j = wait_state(rid, {"done", "failed"});
  ASSERT_EQ(j["state"], "done") << j.dump();
  EXPECT_EQ(j["slot"], slot);
  v = json::parse(http(srv->http(), "GET", "/api/v1/vehicles/FLOW-1", op).body);
  EXPECT_EQ(v["state"], "retrieved");
  const json slots2 = json::parse(http(srv->http(), "GET", "/api/v1/slots", op).body);
  for (const auto& s : slots2["slots"]) {
    if (s["id"] == slot) {
      EXPECT_EQ(s["state"], "free");
    }
  }
}

TEST_F(Flow, CancelDuringTransport_StopsBothRobotsAndStrandsTheCar) {
  const json h = homes();
  auto r1 = robot("R1", h);
  auto r2 = robot("R2", h);
  r1->hold = r2->hold = "transport";
  const int64_t id = submit(park("FLOW-2"));
  wait_state(id, {"transporting"});
  auto c = http(srv->http(), "POST", "/api/v1/jobs/" + std::to_string(id) + "/cancel", op);
  ASSERT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(json::parse(c.body)["state"], "cancelled");
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while ((r1->stops().empty() || r2->stops().empty()) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_FALSE(r1->stops().empty());
  ASSERT_FALSE(r2->stops().empty());
  EXPECT_EQ(r1->stops()[0].cause, "cancel");
  EXPECT_EQ(r1->stops()[0].job_id, id);
  auto v = json::parse(http(srv->http(), "GET", "/api/v1/vehicles/FLOW-2", op).body);
  EXPECT_EQ(v["state"], "stranded");
}

TEST_F(Flow, DeadRobotBeforeTheCar_JobIsReplannedWithTheOtherPair) {
  const json h = homes();
  auto r1 = robot("R1", h);
  auto r2 = robot("R2", h);
  r1->go_silent_on = "approach";
  r2->hold = "approach";
  // Slot A05: with the current planner, R3 finds no path back from A01 in an
  // empty demo garage (icart-plan --park A01 --pair P2 --occupancy 0).
  const int64_t id = submit(park("FLOW-3", "A05"));
  // R1 goes silent during the approach; the job goes back to the queue.
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  bool requeued = false;
  while (!requeued && std::chrono::steady_clock::now() < deadline) {
    auto st = states_of(job(id));
    requeued = st.size() >= 4 && st[3] == "queued";
    std::this_thread::sleep_for(30ms);
  }
  ASSERT_TRUE(requeued) << job(id).dump();
  EXPECT_NE(job(id)["events"][3]["reason"].get<std::string>().find("R1"), std::string::npos);
  // The other pair takes it to the end.
  auto r3 = robot("R3", h);
  auto r4 = robot("R4", h);
  json j = wait_state(id, {"done", "failed"});
  EXPECT_EQ(j["state"], "done") << j.dump();
  EXPECT_TRUE((j["leader"] == "R3" && j["follower"] == "R4") || (j["leader"] == "R4" && j["follower"] == "R3"));
  auto robots = json::parse(http(srv->http(), "GET", "/api/v1/robots", op).body)["robots"];
  EXPECT_EQ(robots[0]["status"], "dead");
  // R2 was told to stop when its partner was lost.
  ASSERT_FALSE(r2->stops().empty());
  EXPECT_EQ(r2->stops()[0].cause, "partner_lost");
}

TEST_F(Flow, Restart_ReplansUntouchedJobsAndFailsCarriedOnes) {
  const json h = homes();
  // 1. A job in its approach when the server dies is re-planned at restart.
  int64_t approaching = 0;
  {
    auto r3 = robot("R3", h);
    auto r4 = robot("R4", h);
    r3->hold = r4->hold = "approach";
    approaching = submit(park("FLOW-5", "A05"));
    wait_state(approaching, {"approaching"});
    srv->kill9();
  }
  start_server();
  json a = job(approaching);
  EXPECT_EQ(a["state"], "queued");
  EXPECT_NE(a["reason"].get<std::string>().find("restart"), std::string::npos);
  {
    auto r3 = robot("R3", h);
    auto r4 = robot("R4", h);
    EXPECT_EQ(wait_state(approaching, {"done", "failed"})["state"], "done");
  }
  // 2. A job whose car was on the robots fails with a reason; the car is stranded.
  int64_t carried = 0;
  {
    auto r1 = robot("R1", h);
    auto r2 = robot("R2", h);
    r1->hold = r2->hold = "lift";
    carried = submit(park("FLOW-4"));
    wait_state(carried, {"lifting"});
    srv->kill9();
  }
  start_server();
  json c = job(carried);
  EXPECT_EQ(c["state"], "failed");
  EXPECT_NE(c["reason"].get<std::string>().find("lifting"), std::string::npos);
  auto v = json::parse(http(srv->http(), "GET", "/api/v1/vehicles/FLOW-4", op).body);
  EXPECT_EQ(v["state"], "stranded");
  auto parked = json::parse(http(srv->http(), "GET", "/api/v1/vehicles/FLOW-5", op).body);
  EXPECT_EQ(parked["state"], "parked");
}

TEST_F(Flow, WaitingRetrieveGoesBeforeAWaitingPark) {
  const json h = homes();
  {
    auto r1 = robot("R1", h);
    auto r2 = robot("R2", h);
    ASSERT_EQ(wait_state(submit(park("FAIR-1", "A05")), {"done", "failed"})["state"], "done");
  }
  // No robot online: both wait. The park was submitted first.
  std::this_thread::sleep_for(300ms);
  const int64_t p = submit(park("FAIR-2", "B05"));
  const int64_t r = submit(R"({"kind":"retrieve","plate":"FAIR-1","exit_bay":"OUT1"})");
  auto r1 = robot("R1", h);
  auto r2 = robot("R2", h);
  wait_state(p, {"done", "failed"});
  wait_state(r, {"done", "failed"});
  auto planned_at = [&](int64_t id) {
    const json d = job(id);
    for (const auto& e : d["events"]) {
      if (e["to"] == "planning") return e["seq"].get<int64_t>();
    }
    return int64_t{-1};
  };
  EXPECT_LT(planned_at(r), planned_at(p));
  EXPECT_EQ(job(r)["state"], "done");
  EXPECT_EQ(job(p)["state"], "done");
}

TEST_F(Flow, RobotClock_StepsGoOutAtTheirPlannedSimulatedTime) {
  start_server({"--plan-clock", "robots"});
  const json h = homes();
  auto r1 = std::make_unique<TestRobot>(srv->robots(), "R1", secret("R1"), h["R1"], true);
  auto r2 = std::make_unique<TestRobot>(srv->robots(), "R2", secret("R2"), h["R2"], true);
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t id = submit(park("CLOCK-1", "A05"));
  json j = wait_state(id, {"done", "failed"}, 20s);
  ASSERT_EQ(j["state"], "done") << j.dump();
  // The job's planned duration is well over a minute of simulated time; on
  // the robots' clock it completes in wall-clock seconds.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 20s);
  EXPECT_EQ(states_of(j).size(), 9u);
}

}  // namespace
