// Whole jobs through a real server and the real planner, with test robots
// that speak the robot protocol and complete each step at once (they jump to
// the end of each trajectory). Checks the scheduler, the job state machine,
// slots and vehicles, cancel, a dead robot, and restart recovery.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <atomic>
#include <cmath>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>

#include "icart/server/server.hpp"
#include "test_robot.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {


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
  json homes() { return robot_poses(srv->http(), op); }
  /// A fake robot at its home from `h` (homes()); `report_clock`: it reports a clock (--plan-clock robots).
  std::unique_ptr<TestRobot> robot(const std::string& id, const json& h, bool report_clock = false) {
    return fake_robot(srv->robots(), id, h, report_clock);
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
  auto r1 = robot("R1", h, true);
  auto r2 = robot("R2", h, true);
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t id = submit(park("CLOCK-1", "A05"));
  json j = wait_state(id, {"done", "failed"}, 20s);
  ASSERT_EQ(j["state"], "done") << j.dump();
  // The job's planned duration is well over a minute of simulated time; on
  // the robots' clock it completes in wall-clock seconds.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 20s);
  EXPECT_EQ(states_of(j).size(), 9u);
}


// ---------------------------------------------------------------- step timing

/// Pose on a trajectory at time t (step-relative): the first pose before it
/// starts (a planned wait), the last after it ends, linear in between.
rp::Sample pose_at(const std::vector<rp::Sample>& v, double t) {
  if (t <= v.front().t) return v.front();
  if (t >= v.back().t) return v.back();
  std::size_t k = 1;
  while (v[k].t < t) ++k;
  const auto& a = v[k - 1];
  const auto& b = v[k];
  const double u = (t - a.t) / (b.t - a.t);
  rp::Sample s = a;
  s.x = a.x + u * (b.x - a.x);
  s.y = a.y + u * (b.y - a.y);
  s.theta = a.theta + u * (b.theta - a.theta);
  return s;
}

/// Whether two robot footprints (2.3 x 1.0 m in garages/demo.json, grown by
/// `grow` on every side) overlap: separating axes.
bool footprints_overlap(const rp::Sample& p, const rp::Sample& q, double grow) {
  const double hl = 1.15 + grow, hw = 0.5 + grow;
  auto corners = [&](const rp::Sample& s) {
    const double c = std::cos(s.theta), n = std::sin(s.theta);
    std::array<std::array<double, 2>, 4> out;
    const double sx[4] = {1, -1, -1, 1}, sy[4] = {1, 1, -1, -1};
    for (int i = 0; i < 4; ++i)
      out[static_cast<std::size_t>(i)] = {s.x + sx[i] * hl * c - sy[i] * hw * n, s.y + sx[i] * hl * n + sy[i] * hw * c};
    return out;
  };
  const auto A = corners(p), B = corners(q);
  for (const auto* P : {&A, &B})
    for (std::size_t i = 0; i < 4; ++i) {
      const auto& e0 = (*P)[i];
      const auto& e1 = (*P)[(i + 1) % 4];
      const double nx = -(e1[1] - e0[1]), ny = e1[0] - e0[0];
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (const auto& c : A) {
        amin = std::min(amin, nx * c[0] + ny * c[1]);
        amax = std::max(amax, nx * c[0] + ny * c[1]);
      }
      for (const auto& c : B) {
        bmin = std::min(bmin, nx * c[0] + ny * c[1]);
        bmax = std::max(bmax, nx * c[0] + ny * c[1]);
      }
      if (amax < bmin || bmax < amin) return false;
    }
  return true;
}

/// First time (step-relative) the two robots' footprints overlap when each
/// follows its trajectory from the step's start, or -1.
double first_overlap(const std::vector<rp::Sample>& a, const std::vector<rp::Sample>& b, double grow) {
  const double end = std::max(a.back().t, b.back().t);
  for (double t = 0; t <= end + 1e-9; t += 0.05)
    if (footprints_overlap(pose_at(a, t), pose_at(b, t), grow)) return t;
  return -1;
}

std::vector<rp::Sample> rebased_on_own_start(std::vector<rp::Sample> v) {
  if (v.empty()) return v;
  const double t0 = v[0].t;
  for (auto& s : v) s.t -= t0;
  return v;
}

std::map<std::string, rp::StepAssign> by_kind(const std::vector<rp::StepAssign>& steps) {
  std::map<std::string, rp::StepAssign> out;
  for (const auto& s : steps) out[std::string(rp::to_string(s.kind))] = s;
  return out;
}

// The server times both robots' trajectories of a step from one instant (the
// step's planned start), so a robot the planner made wait for its partner
// still waits: in this retrieve the planner has one robot wait at the start
// of its approach until the other has passed. Re-basing each robot on its own
// first sample (what the server once did) would have them overlap.
TEST_F(Flow, RobotClock_BothRobotsOfAStepAreTimedFromOneInstantSoPlannedWaitsHold) {
  start_server({"--plan-clock", "robots"});
  const json h = homes();
  auto r1 = robot("R1", h, true);
  auto r2 = robot("R2", h, true);
  // The retrieve from A01 has it (R2 waits 3 s at the start of its
  // approach); the park had one too until the robots kept out of the bays.
  const int64_t id = submit(park("WAIT-1", "A01"));
  json j = wait_state(id, {"done", "failed"}, 20s);
  ASSERT_EQ(j["state"], "done") << j.dump();
  const int64_t rid = submit(R"({"kind":"retrieve","plate":"WAIT-1","exit_bay":"OUT1"})");
  j = wait_state(rid, {"done", "failed"}, 20s);
  ASSERT_EQ(j["state"], "done") << j.dump();
  const auto a = by_kind(r1->steps()), b = by_kind(r2->steps());  // the retrieve's steps (the later)
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u);
  double last_start = -1, longest_wait = 0;
  for (const char* k : {"approach", "dock", "lift", "transport", "lower", "return"}) {
    SCOPED_TRACE(k);
    const auto& sa = a.at(k);
    const auto& sb = b.at(k);
    // One start instant for both, on the robots' clock, in step order.
    EXPECT_GE(sa.start_s, 0.0);
    EXPECT_DOUBLE_EQ(sa.start_s, sb.start_s);
    EXPECT_GT(sa.start_s, last_start);
    last_start = sa.start_s;
    if (sa.trajectory.empty() || sb.trajectory.empty()) continue;
    // The earlier robot starts at the step's instant; the other keeps its wait.
    EXPECT_NEAR(std::min(sa.trajectory.front().t, sb.trajectory.front().t), 0.0, 1e-9);
    longest_wait = std::max({longest_wait, sa.trajectory.front().t, sb.trajectory.front().t});
    EXPECT_LT(first_overlap(sa.trajectory, sb.trajectory, 0.0), 0.0)
        << "the robots' footprints overlap at t = " << first_overlap(sa.trajectory, sb.trajectory, 0.0);
    const double old = first_overlap(rebased_on_own_start(sa.trajectory), rebased_on_own_start(sb.trajectory), 0.0);
    if (old >= 0) std::cout << k << ": re-based on their own starts, the robots would overlap at t = " << old << " s\n";
  }
  EXPECT_GT(longest_wait, 1.0) << "the plan has no wait to keep; the test proves nothing";
}

// A robot that finishes late puts the whole rest of the job late: the next
// step starts after it (never in the robots' past), both robots still from
// one instant, and the server counts the late steps.
TEST_F(Flow, RobotClock_ALateStepShiftsTheRestOfTheJob) {
  start_server({"--plan-clock", "robots"});
  const json h = homes();
  auto r1 = robot("R1", h, true);
  auto r2 = robot("R2", h, true);
  r1->extra_s = 3.0;
  r2->extra_s = 3.0;
  const int64_t id = submit(park("LATE-1", "A01"));
  json j = wait_state(id, {"done", "failed"}, 20s);
  ASSERT_EQ(j["state"], "done") << j.dump();
  const auto sa = r1->steps(), sb = r2->steps();
  const auto da = r1->completed_at(), db = r2->completed_at();
  ASSERT_EQ(sa.size(), 6u);
  ASSERT_EQ(sb.size(), 6u);
  for (std::size_t i = 1; i < sa.size(); ++i) {
    SCOPED_TRACE(std::string(rp::to_string(sa[i].kind)));
    EXPECT_DOUBLE_EQ(sa[i].start_s, sb[i].start_s);
    EXPECT_GE(sa[i].start_s, std::max(da[i - 1], db[i - 1]));  // after both finished the last one
  }
  const auto m = http(srv->http(), "GET", "/metrics", "");
  EXPECT_NE(m.body.find("icart_steps_late_total"), std::string::npos);
  EXPECT_EQ(m.body.find("icart_steps_late_total 0\n"), std::string::npos) << "no step was counted late";
}


// ------------------------------------------- the engine and its planner port

/// The production adapter, with every call the engine makes recorded.
class RecordingPlanner final : public icart::server::JobPlanner {
 public:
  struct Retime {
    std::int64_t job;
    double from, asked;
    icart::server::Retimed got;
    std::chrono::steady_clock::time_point asked_at, answered_at;
  };
  explicit RecordingPlanner(std::unique_ptr<icart::server::JobPlanner> real) : real_(std::move(real)) {}
  icart::server::PlanOutput plan(const icart::server::PlanInput& in) override {
    {
      std::lock_guard lk(mu);
      inputs.push_back(in);
    }
    return real_->plan(in);
  }
  void release(std::int64_t id) override { real_->release(id); }
  void set_parked(const std::string& slot, const std::optional<icart::api::CarDims>& car) override {
    real_->set_parked(slot, car);
  }
  icart::server::Retimed retime(std::int64_t id, double from, double delay) override {
    const auto asked_at = std::chrono::steady_clock::now();
    icart::server::Retimed got;
    if (block_retimes > 0) {  // as the adapter answers when another job's motion is in the way
      --block_retimes;
      got.status = icart::server::Retimed::Status::blocked;
      got.reason = "the test says the way is taken";
    } else {
      got = real_->retime(id, from, delay);
    }
    std::lock_guard lk(mu);
    retimes.push_back({id, from, delay, got, asked_at, std::chrono::steady_clock::now()});
    return got;
  }
  /// The next this many re-timings answer blocked.
  std::atomic<int> block_retimes{0};
  std::mutex mu;
  std::vector<icart::server::PlanInput> inputs;
  std::vector<Retime> retimes;

 private:
  std::unique_ptr<icart::server::JobPlanner> real_;
};

/// icart-server in this process (so the test sees its planner port), on the
/// robots' clock.
struct InProcessServer {
  TempDir dir;
  RecordingPlanner* planner = nullptr;
  std::unique_ptr<icart::server::Server> srv;
  icart::server::BoundPorts ports;
  std::thread runner;
  std::string op, admin;
  icart::server::ServerOptions o;
  explicit InProcessServer(const std::function<void(icart::server::ServerOptions&)>& tweak = {},
                           icart::server::PlannerAdapterOptions planner_opts = {})
      : planner_options(planner_opts) {
    const std::string db = (dir.path / "garage.db").string();
    for (const char* id : {"R1", "R2", "R3", "R4"}) icart::server::set_robot_secret(db, id, std::string(id) + "-secret-0123456789");
    op = icart::server::create_token(db, "operator", "test");
    admin = icart::server::create_token(db, "admin", "test");
    o.garage_file = demo_garage();
    o.db_path = db;
    o.http_port = o.tcp_port = o.robots_port = 0;
    o.heartbeat_interval = 100ms;
    o.heartbeat_timeout = 2000ms;
    o.robot_clock = true;
    if (tweak) tweak(o);
    start();
  }
  icart::server::PlannerAdapterOptions planner_options;
  void start() {
    srv = std::make_unique<icart::server::Server>(o, [this](const icart::layout::Layout& l) {
      auto p = std::make_unique<RecordingPlanner>(icart::server::make_planner_adapter(l, planner_options));
      planner = p.get();
      return p;
    });
    ports = srv->start();
    runner = std::thread([this] { srv->run(); });
  }
  void stop() {
    srv->stop();
    runner.join();
    srv.reset();
  }
  /// A clean stop and a new server on the same DB (new ports, new planner).
  void restart() {
    stop();
    start();
  }
  ~InProcessServer() {
    if (srv) stop();
  }
  json job(int64_t id) { return json::parse(http(ports.http, "GET", "/api/v1/jobs/" + std::to_string(id), op).body); }
  json wait_state(int64_t id, const std::set<std::string>& states) {
    const auto deadline = std::chrono::steady_clock::now() + 20s;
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
    auto r = http(ports.http, "POST", "/api/v1/jobs", op, body);
    EXPECT_EQ(r.status, 201) << r.body;
    return json::parse(r.body)["id"].get<int64_t>();
  }
  json homes() { return robot_poses(ports.http, op); }
  /// A bay's centre, from GET /api/v1/garage.
  std::pair<double, double> bay_xy(const std::string& id) {
    const json g = json::parse(http(ports.http, "GET", "/api/v1/garage", op).body);
    for (const auto& b : g["bays"])
      if (b["id"] == id) return {b["pose"]["x"].get<double>(), b["pose"]["y"].get<double>()};
    ADD_FAILURE() << "no bay " << id;
    return {0, 0};
  }
  std::unique_ptr<TestRobot> robot(const std::string& id, const json& h) { return fake_robot(ports.robots, id, h, true); }
  /// R1 and R2 at home, each finishing every path step `extra_s` late.
  std::array<std::unique_ptr<TestRobot>, 2> late_robots(double extra_s) {
    const json h = homes();
    std::array<std::unique_ptr<TestRobot>, 2> r{robot("R1", h), robot("R2", h)};
    for (auto& x : r) x->extra_s = extra_s;
    return r;
  }
};

// A job that runs late asks the planner to re-time its reservations, and
// the adapter does: every late step is reserved at the delay it runs at.
TEST(Engine, ALateJobHasItsReservationsReTimedByThePlanner) {
  InProcessServer s;
  const auto robots = s.late_robots(3.0);
  const int64_t id = s.submit(R"({"kind":"park","plate":"RETIME-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  const json j = s.wait_state(id, {"done", "failed"});
  ASSERT_EQ(j["state"], "done") << j.dump();
  std::lock_guard lk(s.planner->mu);
  ASSERT_FALSE(s.planner->retimes.empty());
  double last = 0;
  for (const auto& r : s.planner->retimes) {
    EXPECT_EQ(r.job, id);
    ASSERT_EQ(r.got.status, icart::server::Retimed::Status::retimed)
        << "the adapter could not re-time a delay of " << r.asked << " s: " << r.got.reason;
    EXPECT_GE(r.got.delay_s, r.asked);
    EXPECT_GE(r.asked, last);  // the delay only grows
    last = r.asked;
  }
  EXPECT_GT(last, 3.0);  // a path step 3 s late puts the rest of the job at least that late
  const auto m = http(s.ports.http, "GET", "/metrics", "");
  EXPECT_NE(m.body.find("icart_steps_late_unreserved_total 0\n"), std::string::npos) << m.body;
}

// A late step whose re-timing finds the way taken (every delay the planner
// tries meets another job's motion) is held, its robots at rest where the
// last step left them, and re-timed again until a delay is clear: it never
// goes out into motion that is not reserved (in the 3-pair garage run a
// return sent 73 s late, unreserved, met another pair's transport).
TEST(Engine, ALateStepWhoseWayIsTakenIsHeldUntilItsReTimingIsClear) {
  InProcessServer s;
  const auto robots = s.late_robots(3.0);
  s.planner->block_retimes = 4;
  const int64_t id = s.submit(R"({"kind":"park","plate":"HELD-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  const json j = s.wait_state(id, {"done", "failed"});
  ASSERT_EQ(j["state"], "done") << j.dump();
  std::lock_guard lk(s.planner->mu);
  const auto& rt = s.planner->retimes;
  std::size_t blocked = 0, first = rt.size(), last = 0;
  for (std::size_t i = 0; i < rt.size(); ++i) {
    if (rt[i].got.status != icart::server::Retimed::Status::blocked) continue;
    ++blocked;
    first = std::min(first, i);
    last = i;
  }
  ASSERT_EQ(blocked, 4u);
  EXPECT_EQ(last - first, 3u) << "the held step is re-timed again, and nothing else in between";
  ASSERT_GT(rt.size(), last + 1);
  EXPECT_EQ(rt[last + 1].got.status, icart::server::Retimed::Status::retimed);
  EXPECT_GE(rt[last + 1].asked, rt[first].asked) << "the held step is only later";
  // No step reached a robot while its re-timing was blocked; the held one
  // came after the re-timing that found the way clear.
  for (const auto& r : robots) {
    const auto at = r->received_at();
    const auto steps = r->steps();
    std::size_t after = 0;
    for (std::size_t i = 0; i < at.size(); ++i) {
      EXPECT_FALSE(at[i] > rt[first].asked_at && at[i] < rt[last + 1].answered_at)
          << "step " << steps[i].step_id << " was sent while its way was taken";
      if (at[i] >= rt[last + 1].answered_at) ++after;
    }
    EXPECT_GT(after, 0u);
  }
  const auto m = http(s.ports.http, "GET", "/metrics", "");
  EXPECT_NE(m.body.find("icart_steps_held_total 1\n"), std::string::npos) << m.body;
  EXPECT_NE(m.body.find("icart_steps_late_unreserved_total 0\n"), std::string::npos) << m.body;
}

/// R1 and R2 lift the car of a park from IN1 and are stopped in its
/// transport (the job is cancelled): the car is stranded in the bay.
void strand_a_car(InProcessServer& s, const json& h, std::unique_ptr<TestRobot>& r1, std::unique_ptr<TestRobot>& r2,
                  const std::string& plate) {
  if (!r1) r1 = s.robot("R1", h);
  if (!r2) r2 = s.robot("R2", h);
  r1->hold = r2->hold = "transport";
  const int64_t id = s.submit(R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})");
  s.wait_state(id, {"transporting"});
  ASSERT_EQ(http(s.ports.http, "POST", "/api/v1/jobs/" + std::to_string(id) + "/cancel", s.op).status, 200);
}

// A car left lifted by a stopped job is handed to every later plan as an
// obstacle, where the pair holding it stands.
TEST(Engine, AStrandedCarIsAnObstacleForLaterPlans) {
  InProcessServer s;
  const json h = s.homes();
  std::unique_ptr<TestRobot> r1, r2;
  strand_a_car(s, h, r1, r2, "STRAND-1");
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t other = s.submit(R"({"kind":"park","plate":"STRAND-2","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"B10"})");
  s.wait_state(other, {"approaching", "done", "failed"});
  std::lock_guard lk(s.planner->mu);
  ASSERT_EQ(s.planner->inputs.size(), 2u);
  EXPECT_TRUE(s.planner->inputs[0].extra_cars.empty());
  const auto& in = s.planner->inputs[1];
  ASSERT_EQ(in.extra_cars.size(), 1u);
  // The car had not left the bay (the test robots stand docked there).
  const auto [bx, by] = s.bay_xy("IN1");
  EXPECT_NEAR(in.extra_cars[0].pose.x, bx, 0.05);
  EXPECT_NEAR(in.extra_cars[0].pose.y, by, 0.05);
  EXPECT_DOUBLE_EQ(in.extra_cars[0].car.length_m, 4.5);
  EXPECT_DOUBLE_EQ(in.extra_cars[0].car.width_m, 1.8);
}

// A park's car stands in its entry bay until its pair lifts it, and nothing
// reserves it there: every other pair's plan gets it as an obstacle (the
// 3-pair end-to-end run had robots of other pairs drive into such cars).
TEST(Engine, ACarWaitingInItsEntryBayIsAnObstacleForOtherPairsPlans) {
  InProcessServer s;
  const json h = s.homes();
  auto r1 = s.robot("R1", h);
  auto r2 = s.robot("R2", h);
  const int64_t a = s.submit(R"({"kind":"park","plate":"BAY-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  ASSERT_EQ(s.wait_state(a, {"done", "failed"})["state"], "done");
  r1->hold = r2->hold = "approach";  // the pair never gets under the next car
  const int64_t b = s.submit(R"({"kind":"park","plate":"BAY-2","car":{"length_m":4.2,"width_m":1.7},"entry_bay":"IN1","slot":"B10"})");
  s.wait_state(b, {"approaching"});
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t c = s.submit(R"({"kind":"retrieve","plate":"BAY-1","exit_bay":"OUT1"})");
  s.wait_state(c, {"approaching", "done", "failed"});
  std::lock_guard lk(s.planner->mu);
  ASSERT_EQ(s.planner->inputs.size(), 3u);
  EXPECT_TRUE(s.planner->inputs[1].waiting_cars.empty());  // its own car is not a waiting one
  const auto& in = s.planner->inputs[2];
  EXPECT_TRUE(in.extra_cars.empty());
  ASSERT_EQ(in.waiting_cars.size(), 1u);
  const json g = json::parse(http(s.ports.http, "GET", "/api/v1/garage", s.op).body);
  for (const auto& bay : g["bays"])
    if (bay["id"] == "IN1") {
      EXPECT_NEAR(in.waiting_cars[0].pose.x, bay["pose"]["x"].get<double>(), 1e-9);
      EXPECT_NEAR(in.waiting_cars[0].pose.y, bay["pose"]["y"].get<double>(), 1e-9);
    }
  EXPECT_DOUBLE_EQ(in.waiting_cars[0].car.length_m, 4.2);
  EXPECT_DOUBLE_EQ(in.waiting_cars[0].car.width_m, 1.7);
}

// A retrieve to an exit bay that another unfinished retrieve is delivering
// to waits in the queue (that car stands in the bay until its job is done)
// instead of being planned at once and failing ("its goal is blocked").
TEST(Engine, ARetrieveWaitsWhileAnotherDeliversToItsExitBay) {
  InProcessServer s;
  const json h = s.homes();
  auto r1 = s.robot("R1", h);
  auto r2 = s.robot("R2", h);
  const int64_t a = s.submit(R"({"kind":"park","plate":"OUT-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  ASSERT_EQ(s.wait_state(a, {"done", "failed"})["state"], "done");
  const int64_t b = s.submit(R"({"kind":"park","plate":"OUT-2","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"B10"})");
  ASSERT_EQ(s.wait_state(b, {"done", "failed"})["state"], "done");
  r1->hold = r2->hold = "return";  // the first retrieve stays unfinished
  const int64_t c = s.submit(R"({"kind":"retrieve","plate":"OUT-1","exit_bay":"OUT1"})");
  s.wait_state(c, {"returning"});
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t d = s.submit(R"({"kind":"retrieve","plate":"OUT-2","exit_bay":"OUT1"})");
  std::this_thread::sleep_for(1500ms);  // an idle pair (R3, R4) is there all along
  EXPECT_EQ(s.job(d)["state"], "queued") << s.job(d).dump();
  std::lock_guard lk(s.planner->mu);
  EXPECT_EQ(s.planner->inputs.size(), 3u);
}

// ------------------------------------------------ plans blocked by other jobs
//
// tests/server/garages/gate.json is the demo garage with a wall across its
// east end and one gate in it, where the exit bay OUT1 now lies: a car
// standing in OUT1 plugs the gate (planned with bays_for_cars off, so robots
// may pass through OUT1 at all). P2's homes (R3, R4) are east of the wall,
// R1's west, R2's east (so P1 can deliver to OUT1 and both its robots still
// get home).

std::string gate_garage() { return (source_dir() / "tests" / "server" / "garages" / "gate.json").string(); }
/// The gate garage's traffic goes through its exit bay (the gate), which the
/// planner otherwise keeps robots out of unless they work there.
icart::server::PlannerAdapterOptions gate_planner() {
  icart::server::PlannerAdapterOptions p;
  p.bays_for_cars = false;
  return p;
}

std::size_t plans_of(icart::server::JobPlanner* p, int64_t job) {
  auto* rp = static_cast<RecordingPlanner*>(p);
  std::lock_guard lk(rp->mu);
  std::size_t n = 0;
  for (const auto& in : rp->inputs) n += in.job_id == job;
  return n;
}
std::uint64_t metric(unsigned short port, const std::string& name) {
  const std::string body = http(port, "GET", "/metrics", "").body;
  const auto p = body.find("\n" + name + " ");
  if (p == std::string::npos) throw std::runtime_error("no metric " + name);
  return std::stoull(body.substr(p + name.size() + 2));
}

/// The gate garage with a car retrieved by P1 to OUT1 and its job held in
/// its return (unfinished: the car in the gate stays reserved there), P2
/// connected. Returns the retrieve's id.
int64_t plug_the_gate(InProcessServer& s, const json& h, std::unique_ptr<TestRobot>& r1,
                      std::unique_ptr<TestRobot>& r2) {
  r1 = s.robot("R1", h);
  r2 = s.robot("R2", h);
  const int64_t in = s.submit(R"({"kind":"park","plate":"GATE-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A09"})");
  EXPECT_EQ(s.wait_state(in, {"done", "failed"})["state"], "done");
  r1->hold = r2->hold = "return";
  const int64_t out = s.submit(R"({"kind":"retrieve","plate":"GATE-1","exit_bay":"OUT1"})");
  EXPECT_EQ(s.wait_state(out, {"returning", "failed"})["state"], "returning");
  return out;
}

json wait_requeued(InProcessServer& s, int64_t id) {
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  json j;
  while (std::chrono::steady_clock::now() < deadline) {
    j = s.job(id);
    const auto st = states_of(j);
    if (st.size() >= 3 || j["state"] == "failed") return j;
    std::this_thread::sleep_for(30ms);
  }
  ADD_FAILURE() << "job " << id << " was not re-queued: " << j.dump();
  return j;
}

// A park whose way is taken by another job (P2 cannot get through the gate
// while the retrieve's car stands in it) goes back to the queue instead of
// failing, and is planned again as soon as that job ends (the back-off is a
// minute here: only the other job's end can have woken it), then finishes.
TEST(Engine, APlanBlockedByAnotherJobWaitsAndIsPlannedAgainWhenThatJobEnds) {
  InProcessServer s([](icart::server::ServerOptions& o) {
    o.garage_file = gate_garage();
    o.replan_backoff = 60s;
  }, gate_planner());
  const json h = s.homes();
  std::unique_ptr<TestRobot> r1, r2;
  const int64_t plug = plug_the_gate(s, h, r1, r2);
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t b = s.submit(R"({"kind":"park","plate":"GATE-2","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  json j = wait_requeued(s, b);
  ASSERT_EQ(states_of(j), (std::vector<std::string>{"queued", "planning", "queued"})) << j.dump();
  EXPECT_EQ(j["state"], "queued");
  EXPECT_NE(j["reason"].get<std::string>().find("blocked by other jobs"), std::string::npos) << j.dump();
  EXPECT_NE(j["reason"].get<std::string>().find("plan 1 of at most 20"), std::string::npos) << j.dump();
  EXPECT_EQ(j["leader"], "");  // the pair is free for other jobs meanwhile
  EXPECT_EQ(metric(s.ports.http, "icart_plans_blocked_total"), 1u);
  std::this_thread::sleep_for(500ms);
  EXPECT_EQ(s.job(b)["state"], "queued");  // backing off: not planned again
  EXPECT_EQ(plans_of(s.planner, b), 1u);

  ASSERT_EQ(http(s.ports.http, "POST", "/api/v1/jobs/" + std::to_string(plug) + "/cancel", s.op).status, 200);
  j = s.wait_state(b, {"done", "failed"});
  ASSERT_EQ(j["state"], "done") << j.dump();
  const auto st = states_of(j);
  ASSERT_GE(st.size(), 4u);
  EXPECT_EQ(std::vector<std::string>(st.begin(), st.begin() + 4),
            (std::vector<std::string>{"queued", "planning", "queued", "planning"}));
  EXPECT_EQ(plans_of(s.planner, b), 2u);
  EXPECT_EQ(metric(s.ports.http, "icart_plans_failed_total"), 0u);
}

// While the way stays taken, the job is planned again after each back-off
// and fails, with a reason that says so, after its bounded number of plans.
TEST(Engine, APlanBlockedTooOftenFailsWithAReason) {
  InProcessServer s([](icart::server::ServerOptions& o) {
    o.garage_file = gate_garage();
    o.replan_backoff = 100ms;
    o.replan_max_tries = 3;
  }, gate_planner());
  const json h = s.homes();
  std::unique_ptr<TestRobot> r1, r2;
  plug_the_gate(s, h, r1, r2);
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t b = s.submit(R"({"kind":"park","plate":"GATE-3","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
  const json j = s.wait_state(b, {"failed", "done"});
  ASSERT_EQ(j["state"], "failed") << j.dump();
  EXPECT_EQ(states_of(j), (std::vector<std::string>{"queued", "planning", "queued", "planning", "queued", "planning",
                                                    "failed"}));
  const std::string why = j["reason"];
  EXPECT_NE(why.find("planning failed (blocked)"), std::string::npos) << why;
  EXPECT_NE(why.find("each of 3 plans"), std::string::npos) << why;
  EXPECT_NE(why.find("the way is taken by other jobs"), std::string::npos) << why;
  EXPECT_EQ(plans_of(s.planner, b), 3u);
  EXPECT_EQ(metric(s.ports.http, "icart_plans_blocked_total"), 3u);
  // Nothing of it is left behind: its slot is free again, its car not in the garage.
  EXPECT_EQ(http(s.ports.http, "GET", "/api/v1/vehicles/GATE-3", s.op).status, 404);
}

// A job that cannot be done even with no other job in the garage fails at
// its first plan, as before: a retrieve to OUT1 by P2, whose homes are east
// of the gate, leaves the robot that docked west of the car cut off from its
// home by that very car.
TEST(Engine, AJobImpossibleWithoutOtherTrafficFailsAtOnce) {
  InProcessServer s([](icart::server::ServerOptions& o) {
    o.garage_file = gate_garage();
    o.replan_backoff = 100ms;
  }, gate_planner());
  const json h = s.homes();
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t in = s.submit(R"({"kind":"park","plate":"GATE-4","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A09"})");
  ASSERT_EQ(s.wait_state(in, {"done", "failed"})["state"], "done");
  const int64_t out = s.submit(R"({"kind":"retrieve","plate":"GATE-4","exit_bay":"OUT1"})");
  const json j = s.wait_state(out, {"failed", "done"});
  ASSERT_EQ(j["state"], "failed") << j.dump();
  EXPECT_EQ(states_of(j), (std::vector<std::string>{"queued", "planning", "failed"}));
  const std::string why = j["reason"];
  EXPECT_NE(why.find("planning failed (no_path)"), std::string::npos) << why;
  EXPECT_EQ(why.find("blocked"), std::string::npos) << why;
  EXPECT_EQ(plans_of(s.planner, out), 1u);
  EXPECT_EQ(metric(s.ports.http, "icart_plans_blocked_total"), 0u);
  // The car stays parked where it was.
  EXPECT_EQ(json::parse(http(s.ports.http, "GET", "/api/v1/vehicles/GATE-4", s.op).body)["state"], "parked");
}

// ------------------------------------------------ stranded cars, restarts
//
// A car left lifted by a stopped job stays an obstacle for every later plan,
// also after a restart (the list is in the DB), and is refused for retrieve,
// until an admin clears it (POST /api/v1/vehicles/{plate}/clear) once it has
// been moved by hand.
TEST(Engine, AStrandedCarStaysAnObstacleAcrossARestartUntilAnAdminClearsIt) {
  InProcessServer s;
  json h = s.homes();
  const std::string park_in_bay = R"(,"car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})";
  {
    std::unique_ptr<TestRobot> r1 = s.robot("R1", h), r2 = s.robot("R2", h);
    const int64_t keep = s.submit(R"({"kind":"park","plate":"KEEP-1","slot":"A01")" + park_in_bay);
    ASSERT_EQ(s.wait_state(keep, {"done", "failed"})["state"], "done");
    strand_a_car(s, h, r1, r2, "STRAND-1");
  }
  s.restart();
  auto vehicle = [&](const std::string& plate) {
    return json::parse(http(s.ports.http, "GET", "/api/v1/vehicles/" + plate, s.op).body);
  };
  EXPECT_EQ(vehicle("STRAND-1")["state"], "stranded");
  EXPECT_EQ(http(s.ports.http, "POST", "/api/v1/jobs", s.op, R"({"kind":"retrieve","plate":"STRAND-1","exit_bay":"OUT1"})").status, 409);

  const auto [bx, by] = s.bay_xy("IN1");
  const json where = vehicle("STRAND-1");  // the operator is told where it was left
  ASSERT_TRUE(where.contains("position")) << where.dump();
  EXPECT_NEAR(where["position"]["x"].get<double>(), bx, 0.05);
  EXPECT_NEAR(where["position"]["y"].get<double>(), by, 0.05);
  h = s.homes();
  auto r1 = s.robot("R1", h);
  auto r2 = s.robot("R2", h);
  // The car still stands in IN1 after the restart: a park from there cannot
  // even pick its car up, and fails at once (no other job is in the way).
  const int64_t blocked = s.submit(R"({"kind":"park","plate":"STRAND-2")" + park_in_bay);
  json j = s.wait_state(blocked, {"done", "failed"});
  EXPECT_EQ(j["state"], "failed") << j.dump();
  EXPECT_EQ(states_of(j), (std::vector<std::string>{"queued", "planning", "failed"}));
  // Every plan has it as an obstacle where it was left.
  const int64_t out = s.submit(R"({"kind":"retrieve","plate":"KEEP-1","exit_bay":"OUT1"})");
  ASSERT_EQ(s.wait_state(out, {"done", "failed"})["state"], "done");
  {
    std::lock_guard lk(s.planner->mu);
    ASSERT_EQ(s.planner->inputs.size(), 2u);
    for (const auto& in : s.planner->inputs) {
      ASSERT_EQ(in.extra_cars.size(), 1u);
      EXPECT_NEAR(in.extra_cars[0].pose.x, bx, 0.05);
      EXPECT_NEAR(in.extra_cars[0].pose.y, by, 0.05);
      EXPECT_DOUBLE_EQ(in.extra_cars[0].car.length_m, 4.5);
    }
  }

  // Clearing it is an admin's call, for a stranded car only, into a real slot.
  const std::string clear = "/api/v1/vehicles/STRAND-1/clear";
  EXPECT_EQ(http(s.ports.http, "POST", clear, s.op).status, 403);
  EXPECT_EQ(http(s.ports.http, "POST", "/api/v1/vehicles/KEEP-1/clear", s.admin).status, 409);
  EXPECT_EQ(http(s.ports.http, "POST", "/api/v1/vehicles/NOBODY/clear", s.admin).status, 404);
  EXPECT_EQ(http(s.ports.http, "POST", clear, s.admin, R"({"slot":"NOPE"})").status, 422);
  EXPECT_EQ(http(s.ports.http, "POST", clear, s.admin, R"({"slto":"A02"})").status, 400);
  EXPECT_EQ(vehicle("STRAND-1")["state"], "stranded");  // none of that changed anything
  const auto c = http(s.ports.http, "POST", clear, s.admin);
  ASSERT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(json::parse(c.body)["state"], "retrieved");  // taken out of the garage by hand
  EXPECT_FALSE(json::parse(c.body).contains("position"));
  EXPECT_EQ(http(s.ports.http, "POST", clear, s.admin).status, 409);

  // Gone for good: after another restart no plan has it, and IN1 works again.
  r1.reset();
  r2.reset();
  s.restart();
  h = s.homes();
  r1 = s.robot("R1", h);
  r2 = s.robot("R2", h);
  const int64_t again = s.submit(R"({"kind":"park","plate":"STRAND-1")" + park_in_bay);
  ASSERT_EQ(s.wait_state(again, {"done", "failed"})["state"], "done");
  std::lock_guard lk(s.planner->mu);
  ASSERT_EQ(s.planner->inputs.size(), 1u);
  EXPECT_TRUE(s.planner->inputs[0].extra_cars.empty());
}

// Cleared into a slot, the car is parked there: the slot is occupied, the
// planner has the car there, and it can be retrieved.
TEST(Engine, AStrandedCarClearedIntoASlotIsParkedThere) {
  InProcessServer s;
  const json h = s.homes();
  std::unique_ptr<TestRobot> r1, r2;
  strand_a_car(s, h, r1, r2, "MOVED-1");
  const auto c = http(s.ports.http, "POST", "/api/v1/vehicles/MOVED-1/clear", s.admin, R"({"slot":"B03"})");
  ASSERT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(json::parse(c.body)["state"], "parked");
  EXPECT_EQ(json::parse(c.body)["slot"], "B03");
  bool occupied = false;
  const json slots = json::parse(http(s.ports.http, "GET", "/api/v1/slots", s.op).body);
  for (const auto& sl : slots["slots"])
    if (sl["id"] == "B03") occupied = sl["state"] == "occupied" && sl["plate"] == "MOVED-1";
  EXPECT_TRUE(occupied) << slots.dump();
  auto r3 = s.robot("R3", h);
  auto r4 = s.robot("R4", h);
  const int64_t out = s.submit(R"({"kind":"retrieve","plate":"MOVED-1","exit_bay":"OUT1"})");
  const json j = s.wait_state(out, {"done", "failed"});
  EXPECT_EQ(j["state"], "done") << j.dump();
  EXPECT_EQ(j["slot"], "B03");
}

// A park records where its pair set the car down (between the two robots as
// they report themselves when the lower completes), and the car's retrieve
// is planned from there, not from the slot's centre: a car left 4 cm and
// 0.8 deg off put a robot docked on the centre outside its lifter's reach
// (the 2-pair benchmark). A recorded pose implausibly far from the slot is
// not trusted.
TEST(Engine, AParkRecordsWhereItsCarWasSetDownAndItsRetrieveDocksThere) {
  InProcessServer s;
  const json h = s.homes();
  auto r1 = s.robot("R1", h), r2 = s.robot("R2", h);
  json slot;
  const json slots = json::parse(http(s.ports.http, "GET", "/api/v1/slots", s.op).body);
  for (const auto& sl : slots["slots"])
    if (sl["id"] == "A01") slot = sl["pose"];
  ASSERT_FALSE(slot.is_null()) << slots.dump();
  auto run = [&](const std::string& plate, double dx, double dy, double dth) -> std::pair<json, icart::api::Pose2> {
    // The car set down off the centre; its robots docked 1.4 m either side.
    const double cx = slot["x"].get<double>() + dx, cy = slot["y"].get<double>() + dy;
    const double th = slot["theta"].get<double>() + dth;
    for (auto* r : {r1.get(), r2.get()}) {
      const double side = r == r1.get() ? 1.4 : -1.4;
      r->after_transport = std::array<double, 3>{cx - side * std::sin(th), cy + side * std::cos(th), th};
    }
    const int64_t in = s.submit(R"({"kind":"park","plate":")" + plate +
                                R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1","slot":"A01"})");
    EXPECT_EQ(s.wait_state(in, {"done", "failed"})["state"], "done");
    const json v = json::parse(http(s.ports.http, "GET", "/api/v1/vehicles/" + plate, s.op).body);
    const int64_t out = s.submit(R"({"kind":"retrieve","plate":")" + plate + R"(","exit_bay":"OUT1"})");
    EXPECT_EQ(s.wait_state(out, {"done", "failed"})["state"], "done");
    std::lock_guard lk(s.planner->mu);
    EXPECT_EQ(s.planner->inputs.back().job_id, out);
    return {v, s.planner->inputs.back().car_pickup};
  };
  const auto [v, pickup] = run("SETDOWN-1", 0.03, -0.025, 0.014);
  ASSERT_EQ(v["state"], "parked") << v.dump();
  ASSERT_TRUE(v.contains("position")) << v.dump();
  const double cx = slot["x"].get<double>() + 0.03, cy = slot["y"].get<double>() - 0.025;
  EXPECT_NEAR(v["position"]["x"].get<double>(), cx, 1e-6);
  EXPECT_NEAR(v["position"]["y"].get<double>(), cy, 1e-6);
  EXPECT_NEAR(v["position"]["theta"].get<double>(), slot["theta"].get<double>() + 0.014, 1e-6);
  EXPECT_NEAR(pickup.x, cx, 1e-6);
  EXPECT_NEAR(pickup.y, cy, 1e-6);
  EXPECT_NEAR(pickup.theta, slot["theta"].get<double>() + 0.014, 1e-6);
  // Half a metre off: recorded as measured, but the retrieve docks on the centre.
  const auto [far, far_pickup] = run("SETDOWN-2", 0.5, 0.0, 0.0);
  EXPECT_NEAR(far["position"]["x"].get<double>(), slot["x"].get<double>() + 0.5, 1e-6);
  EXPECT_NEAR(far_pickup.x, slot["x"].get<double>(), 1e-9);
  EXPECT_NEAR(far_pickup.y, slot["y"].get<double>(), 1e-9);
  // Once retrieved, the car has no position any more.
  EXPECT_FALSE(json::parse(http(s.ports.http, "GET", "/api/v1/vehicles/SETDOWN-1", s.op).body).contains("position"));
}

// ------------------------------------------- admission under a busy store
//
// Every submission that passes the garage's geometry checks is answered by
// the committer after its transaction: accepted (201) or refused inside it
// (404 absent plate, 409 plate already in the garage). Under heavy load such
// answers were once left out for more than 30 s while the write connection
// was kept busy by other writers (the telemetry of a transport, robot poses,
// state changes). Here several clients send a stream of such submissions,
// rejections interleaved with accepted jobs, while a pair holds a transport
// and floods the server with telemetry: each request must get its own,
// documented answer. (The latencies are printed, not asserted; the read
// guard only turns a hang into a failure.)
TEST(Admission, EveryCommitterAnswerArrivesWhileOtherWritersKeepTheStoreBusy) {
  InProcessServer s;
  const json h = s.homes();
  auto r1 = s.robot("R1", h);
  auto r2 = s.robot("R2", h);
  r1->hold = r2->hold = "transport";
  const int64_t busy = s.submit(R"({"kind":"park","plate":"BUSY-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})");
  ASSERT_EQ(s.wait_state(busy, {"transporting", "failed"})["state"], "transporting");
  r1->flood_telemetry = true;
  r2->flood_telemetry = true;

  constexpr int kClients = 6, kRounds = 40;
  std::mutex mu;
  std::vector<std::string> wrong;
  std::vector<double> reject_ms, accept_ms;
  std::vector<std::thread> clients;
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&, c] {
      Conn conn(s.ports.http);
      auto ask = [&](const std::string& body, int want, std::vector<double>& lat) {
        const auto t0 = std::chrono::steady_clock::now();
        if (!conn.send_all(request_text("POST", "/api/v1/jobs", s.op, body))) {
          std::lock_guard lk(mu);
          wrong.push_back("send failed: " + body);
          return;
        }
        const auto r = read_response(conn, 60s);
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        std::lock_guard lk(mu);
        if (!r) wrong.push_back("no answer within 60 s to " + body);
        else if (r->status != want) wrong.push_back(std::to_string(r->status) + " for " + body + ": " + r->body);
        else lat.push_back(ms);
      };
      for (int i = 0; i < kRounds; ++i) {
        const std::string plate = "ADM-" + std::to_string(c) + "-" + std::to_string(i);
        ask(R"({"kind":"retrieve","plate":"ABSENT-)" + plate + R"(","exit_bay":"OUT1"})", 404, reject_ms);
        ask(R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})", 201,
            accept_ms);
        ask(R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})", 409,
            reject_ms);
        ask(R"({"kind":"retrieve","plate":")" + plate + R"(","exit_bay":"OUT1"})", 409, reject_ms);
      }
    });
  }
  for (auto& t : clients) t.join();
  r1->flood_telemetry = false;
  r2->flood_telemetry = false;
  for (const auto& w : wrong) ADD_FAILURE() << w;
  EXPECT_EQ(reject_ms.size(), static_cast<std::size_t>(kClients * kRounds * 3));
  EXPECT_EQ(accept_ms.size(), static_cast<std::size_t>(kClients * kRounds));
  EXPECT_GT(r1->telemetry_sent + r2->telemetry_sent, 0);
  auto summary = [](std::vector<double> v) {
    if (v.empty()) return std::string("none");
    std::sort(v.begin(), v.end());
    char b[96];
    std::snprintf(b, sizeof b, "p50 %.1f ms, p99 %.1f ms, max %.1f ms", v[v.size() / 2], v[v.size() * 99 / 100], v.back());
    return std::string(b);
  };
  std::cout << "rejections: " << reject_ms.size() << " (" << summary(reject_ms) << "); accepted: " << accept_ms.size()
            << " (" << summary(accept_ms) << "); telemetry messages: " << r1->telemetry_sent + r2->telemetry_sent
            << "\n";
  // Every accepted job is there, queued (the only pair is busy).
  const json q = json::parse(http(s.ports.http, "GET", "/api/v1/jobs?state=queued&limit=500", s.op).body);
  EXPECT_EQ(q["jobs"].size(), static_cast<std::size_t>(kClients * kRounds));
}

}  // namespace
