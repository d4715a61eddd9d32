// What the dashboard reads from a real icart-server: robot events as robots
// move, a job's planned paths while it runs, its transport telemetry (stored
// only from the job's robots in their roles) and the estimation error
// x_ef - r. Two test robots drive a park job (dispatch-early); the leader
// reports a reference that moves, the follower an estimate 2 mm behind it.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <thread>

#include "robot_client.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {

std::string secret(const std::string& id) { return id + "-secret-0123456789"; }

/// Completes every step; during the transport it sends 40 telemetry samples
/// (20 Hz) in batches of 10 and moves its reported pose, then completes. It
/// holds the lower step until `release_lower` (so a test can look at the
/// running job).
class DashRobot {
 public:
  DashRobot(unsigned short port, std::string id, json home) : id_(std::move(id)), rc_(port) {
    auto res = rc_.authenticate(id_, secret(id_));
    if (!res || !res->ok) throw std::runtime_error("robot auth failed");
    x_ = home["x"];
    y_ = home["y"];
    th_ = home["theta"];
    rc_.send(rp::StateReport{{x_, y_, th_}, rp::RobotMode::idle, false, 0, "", -1.0});
    thread_ = std::thread([this] { loop(); });
  }
  ~DashRobot() {
    stop_ = true;
    thread_.join();
  }
  std::atomic<bool> release_lower{false};
  std::atomic<bool> in_lower{false};
  /// Sends telemetry for a job in a role it does not have.
  void send_foreign_telemetry(std::int64_t job) {
    rp::Telemetry t{job, "x", rp::Role::leader, {{1.0, 9, 9, 9, 9, 9, 9}}};
    rc_.send(t);
  }

 private:
  void loop() {
    std::int64_t seq = 0;
    auto last_hb = std::chrono::steady_clock::now();
    while (!stop_) {
      if (std::chrono::steady_clock::now() - last_hb > 100ms) {
        rc_.send(rp::Heartbeat{++seq, -1.0});
        last_hb = std::chrono::steady_clock::now();
      }
      auto m = rc_.recv(20ms);
      if (!m) continue;
      auto* s = std::get_if<rp::StepAssign>(&*m);
      if (!s) continue;
      if (s->kind == rp::StepKind::lower) {
        in_lower = true;
        while (!release_lower && !stop_) {
          rc_.send(rp::Heartbeat{++seq, -1.0});
          std::this_thread::sleep_for(50ms);
        }
      }
      if (s->kind == rp::StepKind::transport) {
        const bool leader = s->role == rp::Role::leader;
        rp::Telemetry t{s->job_id, s->step_id, s->role, {}};
        for (int i = 0; i < 40; ++i) {
          const double clock = 100.0 + 0.05 * i + (leader ? 0.0 : 0.01);
          const double r = 5.0 + 0.2 * (clock - 100.0);  // the reference moves at 0.2 m/s
          t.samples.push_back({clock, leader ? 40.0 : -38.0, 1.0 * i, 0.5, leader ? r : r - 0.002, 8.9, 1.5});
          if (t.samples.size() == 10) {
            rc_.send(t);
            t.samples.clear();
          }
        }
      }
      if (!s->trajectory.empty()) {
        // Two reports along the way: the server turns moves into robot events.
        const auto& mid = s->trajectory[s->trajectory.size() / 2];
        rc_.send(rp::StateReport{{mid.x, mid.y, mid.theta}, rp::RobotMode::busy, false, s->job_id, s->step_id, -1.0});
        x_ = s->trajectory.back().x;
        y_ = s->trajectory.back().y;
        th_ = s->trajectory.back().theta;
      }
      rc_.send(rp::StateReport{{x_, y_, th_}, rp::RobotMode::busy, false, s->job_id, s->step_id, -1.0});
      rc_.send(rp::StepCompleted{s->job_id, s->step_id, -1.0});
    }
  }
  std::string id_;
  RobotClient rc_;
  double x_ = 0, y_ = 0, th_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST(DashboardApi, PosesPlanTelemetryAndEstimationErrorOfAParkJob) {
  TempDir dir;
  const auto db = dir.path / "garage.db";
  for (const char* id : {"R1", "R2"}) add_robot(db, id, secret(id), dir.path);
  const std::string op = make_token(db, "operator");
  ServerProc srv(dir.path, {"--dispatch-early", "--heartbeat-interval-ms", "100", "--heartbeat-timeout-ms", "1000"});
  // The event stream, read as the dashboard reads it.
  Conn sse(srv.http());
  sse.send_all("GET /api/v1/events HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + op + "\r\n\r\n");
  ASSERT_TRUE(sse.read_until([](const std::string& b) { return b.find(": connected") != std::string::npos; }, 5s));

  json homes;
  const json robots = json::parse(http(srv.http(), "GET", "/api/v1/robots", op).body);
  for (const auto& r : robots["robots"]) {
    homes[r["id"].get<std::string>()] = r["pose"];
  }
  DashRobot r1(srv.robots(), "R1", homes["R1"]), r2(srv.robots(), "R2", homes["R2"]);
  auto sub = http(srv.http(), "POST", "/api/v1/jobs", op,
                  R"({"kind":"park","plate":"DASH-1","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})");
  ASSERT_EQ(sub.status, 201) << sub.body;
  const auto id = json::parse(sub.body)["id"].get<std::int64_t>();
  const std::string base = "/api/v1/jobs/" + std::to_string(id);

  // Held in lowering: the job runs, its plan is served.
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (!(r1.in_lower && r2.in_lower) && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(20ms);
  ASSERT_TRUE(r1.in_lower && r2.in_lower) << http(srv.http(), "GET", base, op).body;
  auto plan = http(srv.http(), "GET", base + "/plan", op);
  ASSERT_EQ(plan.status, 200) << plan.body;
  const json p = json::parse(plan.body);
  EXPECT_EQ(p["job_id"], id);
  std::set<std::string> steps;
  for (const auto& path : p["paths"]) {
    steps.insert(path["step"].get<std::string>());
    EXPECT_GE(path["points"].size(), 2u);
    EXPECT_LE(path["points"].size(), 300u);
    EXPECT_EQ(path["points"][0].size(), 3u);
  }
  EXPECT_TRUE(steps.count("approach") && steps.count("transport") && steps.count("return")) << plan.body;
  EXPECT_TRUE(p["leader_dock_offset"].contains("y"));
  // Telemetry claiming the leader's role from the follower is refused.
  const std::string leader = json::parse(http(srv.http(), "GET", base, op).body)["leader"];
  (leader == "R1" ? r2 : r1).send_foreign_telemetry(id);

  r1.release_lower = true;
  r2.release_lower = true;
  for (int i = 0; i < 300; ++i) {
    if (json::parse(http(srv.http(), "GET", base, op).body)["state"] == "done") break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_EQ(json::parse(http(srv.http(), "GET", base, op).body)["state"], "done");
  EXPECT_EQ(http(srv.http(), "GET", base + "/plan", op).status, 404);  // ended: no plan any more

  // The telemetry writer is asynchronous: wait for all 80 samples.
  json t;
  for (int i = 0; i < 100; ++i) {
    auto r = http(srv.http(), "GET", base + "/telemetry", op);
    ASSERT_EQ(r.status, 200) << r.body;
    t = json::parse(r.body);
    if (!t["leader"].is_null() && !t["follower"].is_null() && t["leader"]["samples"].size() == 40 &&
        t["follower"]["samples"].size() == 40)
      break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_FALSE(t["leader"].is_null()) << t.dump();
  EXPECT_EQ(t["leader"]["robot"], leader);
  ASSERT_EQ(t["leader"]["samples"].size(), 40u);
  ASSERT_EQ(t["follower"]["samples"].size(), 40u);
  EXPECT_DOUBLE_EQ(t["leader"]["samples"][0][1].get<double>(), 40.0);  // the foreign sample (fx 9) was not kept
  EXPECT_DOUBLE_EQ(t["follower"]["samples"][3][1].get<double>(), -38.0);
  // x_ef - r with r interpolated at the follower's clock: -2 mm in x, 0 in y and theta.
  ASSERT_GE(t["error"].size(), 38u);
  for (const auto& e : t["error"]) {
    EXPECT_NEAR(e[1].get<double>(), -0.002, 1e-9);
    EXPECT_NEAR(e[2].get<double>(), 0.0, 1e-12);
    EXPECT_NEAR(e[3].get<double>(), 0.0, 1e-12);
  }
  EXPECT_EQ(http(srv.http(), "GET", "/api/v1/jobs/999/telemetry", op).status, 404);
  EXPECT_EQ(http(srv.http(), "GET", "/api/v1/jobs/999/plan", op).status, 404);

  // Robot events carried the moves (more than the idle/busy changes).
  sse.read_until([](const std::string&) { return false; }, 500ms);  // everything sent so far
  std::size_t robot_events = 0;
  std::set<std::pair<long, long>> poses;
  const std::string& b = sse.buffer();
  for (std::size_t at = b.find("event: robot\ndata: "); at != std::string::npos; at = b.find("event: robot\ndata: ", at + 1)) {
    const std::size_t start = at + 19, end = b.find('\n', start);
    const json ev = json::parse(b.substr(start, end - start), nullptr, false);
    if (!ev.is_object() || !ev["robot"]["pose"]["x"].is_number()) {
      ADD_FAILURE() << "robot event " << b.substr(start, end - start);
      continue;
    }
    ++robot_events;
    poses.insert({std::lround(ev["robot"]["pose"]["x"].get<double>() * 100), std::lround(ev["robot"]["pose"]["y"].get<double>() * 100)});
  }
  EXPECT_GE(poses.size(), 6u) << robot_events << " robot events";
}
