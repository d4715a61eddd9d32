// Faults in the middle of a job: a cancel, the server SIGKILLed and
// restarted on its DB, the follower's agent killed, packet loss on the
// partner link.
#include "e2e.hpp"

#include <csignal>
#include <nlohmann/json.hpp>

using namespace icart;
using namespace icart::e2e;
using nlohmann::json;

namespace {

// Waits until the job is transporting and its car has moved `d` metres off the bay.
bool in_transport(const launch::Garage& g, std::int64_t id, const std::string& plate, const layout::Pose2& bay, double d) {
  const auto api = g.rest();
  return wait_until(
      [&] {
        const auto j = api.job(id);
        if (!j || j->terminal()) return true;
        if (j->state != "transporting") return false;
        const auto s = g.sim_status();
        const auto* c = s.car(plate);
        return c && std::hypot(c->x - bay.x, c->y - bay.y) >= d;
      },
      300s, 20ms) &&
         api.job(id).value_or(launch::JobInfo{}).state == "transporting";
}

}  // namespace

TEST(E2E, CancelInTheMiddleOfATransportStopsUnderControlAndStrandsTheCar) {
  launch::Garage g(options("garages/demo.json", {"P1"}));
  const auto L = layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::string plate = "E2E-C1";
  const std::int64_t id = arrive_and_park(g, plate, "IN1");
  ASSERT_GT(id, 0);
  ASSERT_TRUE(in_transport(g, id, plate, L.find_bay("IN1")->pose, 1.0));
  const auto c = api.cancel(id);
  EXPECT_TRUE(c.ok()) << c.status << " " << c.body;
  const auto j = api.wait_job(id, 60s);
  ASSERT_TRUE(j.has_value());
  EXPECT_EQ(j->state, "cancelled") << j->reason;
  // Controlled stop: within a few simulated seconds everything is still,
  // the car is held up by both robots.
  ASSERT_TRUE(wait_until(
      [&] {
        const auto a = g.sim_status();
        std::this_thread::sleep_for(300ms);
        const auto b = g.sim_status();
        return b.t > a.t + 1.0 && max_motion(a, b) < 1e-3;
      },
      60s, 10ms));
  const auto s = g.sim_status();
  ASSERT_NE(s.car(plate), nullptr);
  EXPECT_TRUE(s.car(plate)->carried) << "the car was set down or dropped";
  for (const auto& r : s.robots)
    if (r.id == j->leader || r.id == j->follower) {
      EXPECT_TRUE(r.lifted) << r.id;
    }
  // What docs/server.md says the early end leaves behind: the car is stranded.
  {
    Db db(g.db_path());
    EXPECT_EQ(col(db.one("select state from jobs where id=" + std::to_string(id)), "state"), "cancelled");
    EXPECT_EQ(col(db.one("select state from vehicles where plate=" + q(plate)), "state"), "stranded");
    const auto v = json::parse(api.request("GET", "/api/v1/vehicles/" + plate).body);
    EXPECT_EQ(v.value("state", ""), "stranded");
  }
  // The robots report stopped, not idle: they hold the car.
  const auto robots = json::parse(api.request("GET", "/api/v1/robots").body);
  for (const auto& r : robots["robots"])
    if (r["id"] == j->leader || r["id"] == j->follower) {
      EXPECT_EQ(r["status"], "stopped") << r.dump();
    }
  const auto rep = g.stop();
  ASSERT_TRUE(g.final_report().has_value());
  EXPECT_EQ(rep.contacts.size(), 0u) << contacts_text(rep);
}

TEST(E2E, ServerKilledMidJobRestartsOnItsDbAndKeepsEveryAcknowledgedJob) {
  // P1 takes IN1, P3 IN2 (paths apart: see the follower test below).
  launch::Garage g(options("garages/large.json", {"P1", "P3"}));
  const auto L = layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::int64_t a = arrive_and_park(g, "E2E-D1", "IN1");
  ASSERT_GT(a, 0);
  ASSERT_TRUE(in_transport(g, a, "E2E-D1", L.find_bay("IN1")->pose, 1.0));
  // A second job, acknowledged just before the crash (queued or planning).
  const std::int64_t b = arrive_and_park(g, "E2E-D2", "IN2");
  ASSERT_GT(b, 0);
  g.signal(launch::Proc::server, SIGKILL);
  ASSERT_EQ(g.wait_exit(launch::Proc::server, 10s), 128 + SIGKILL);
  // What the DB holds at the crash: both acknowledged jobs.
  std::map<std::int64_t, std::string> at_crash;
  {
    Db db(g.db_path());
    for (const auto& r : db.query("select id, state, plate, bay, kind from jobs order by id"))
      at_crash[std::stoll(r.at("id"))] = r.at("state");
    EXPECT_EQ(col(db.one("select plate from jobs where id=" + std::to_string(b)), "plate"), "E2E-D2");
  }
  ASSERT_EQ(at_crash.size(), 2u);
  EXPECT_EQ(at_crash[a], "transporting");
  std::cout << "at the crash: job " << a << " " << at_crash[a] << ", job " << b << " " << at_crash[b] << "\n";

  g.restart_server();
  // Every agent reconnects by itself (back-off, challenge-response) and
  // reports where it is and what it does: P3's (R5, R6) idle, and they take
  // the re-planned job; P1's (R1, R2) hold the stranded car up and report
  // stopped with the lifter raised, so they get no work until an operator
  // has checked the car.
  ASSERT_TRUE(wait_until(
      [&] {
        const auto rs = json::parse(api.request("GET", "/api/v1/robots").body, nullptr, false);
        int stopped = 0;
        if (rs.is_object() && rs.contains("robots"))
          for (const auto& r : rs["robots"])
            if ((r["id"] == "R1" || r["id"] == "R2") && r["status"] == "stopped") ++stopped;
        return stopped == 2;
      },
      60s))
      << "P1's robots did not reconnect as stopped: " << api.request("GET", "/api/v1/robots").body;
  // Recovery rules (docs/server.md, Restart).
  const auto ja = api.wait_job(a, 30s);
  ASSERT_TRUE(ja.has_value());
  EXPECT_EQ(ja->state, "failed");
  EXPECT_FALSE(ja->reason.empty());
  std::cout << "job " << a << " after restart: " << ja->state << ": " << ja->reason << "\n";
  {
    Db db(g.db_path());
    EXPECT_EQ(col(db.one("select state from vehicles where plate='E2E-D1'"), "state"), "stranded");
  }
  const std::string sb = at_crash[b];
  const auto jb = api.wait_job(b, 400s);
  ASSERT_TRUE(jb.has_value());
  if (sb == "queued" || sb == "planning" || sb == "approaching") {
    EXPECT_EQ(jb->state, "done") << jb->reason;
    Db db(g.db_path());
    EXPECT_EQ(col(db.one("select state from vehicles where plate='E2E-D2'"), "state"), "parked");
    if (sb != "queued") {
      bool replanned = false;
      for (const auto& e : db.query("select reason from job_events where job_id=" + std::to_string(b)))
        replanned |= e.at("reason").find("restart") != std::string::npos;
      EXPECT_TRUE(replanned) << "re-queue at restart not recorded";
    }
    const auto* sl = L.find_slot(jb->slot);
    ASSERT_NE(sl, nullptr);
    EXPECT_TRUE(car_at(g.sim_status(), "E2E-D2", sl->pose, "slot " + jb->slot));
  } else {
    EXPECT_EQ(jb->state, "failed") << "stored " << sb;
  }
  EXPECT_EQ(api.jobs().size(), 2u);
  g.stop();
}

TEST(E2E, FollowerKilledMidTransportLeaderStopsJobFailsOtherPairWorks) {
  // P1 (homes H1, H2) takes IN1, P3 (H5, H6, further north) takes IN2: their
  // paths do not cross, so the other pair's job is independent of the fault.
  launch::Garage g(options("garages/large.json", {"P1", "P3"}));
  const auto L = layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::int64_t a = arrive_and_park(g, "E2E-E1", "IN1");
  const std::int64_t b = arrive_and_park(g, "E2E-E2", "IN2");
  ASSERT_GT(a, 0);
  ASSERT_GT(b, 0);
  ASSERT_TRUE(in_transport(g, a, "E2E-E1", L.find_bay("IN1")->pose, 1.0));
  const auto ja = *api.job(a);
  const std::string leader = ja.leader, follower = ja.follower;
  g.signal_agent(follower, SIGKILL);
  ASSERT_EQ(g.wait_agent_exit(follower, 10s), 128 + SIGKILL);
  const auto end = api.wait_job(a, 60s);
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->state, "failed");
  EXPECT_NE(end->reason.find(follower), std::string::npos) << end->reason;
  std::cout << "job " << a << ": " << end->reason << "\n";
  // The leader stops on the link's silence and holds still.
  ASSERT_TRUE(wait_until(
      [&] {
        const auto s1 = g.sim_status();
        std::this_thread::sleep_for(300ms);
        const auto s2 = g.sim_status();
        const launch::SimRobot *r1 = nullptr, *r2 = nullptr;
        for (const auto& r : s1.robots)
          if (r.id == leader) r1 = &r;
        for (const auto& r : s2.robots)
          if (r.id == leader) r2 = &r;
        return r1 && r2 && s2.t > s1.t + 1.0 && std::hypot(r1->x - r2->x, r1->y - r2->y) < 1e-3;
      },
      60s, 10ms));
  // It reports stopped (holding the car), not idle: it will not be given work.
  const auto robots = json::parse(api.request("GET", "/api/v1/robots").body);
  for (const auto& r : robots["robots"]) {
    if (r["id"] == leader) {
      EXPECT_EQ(r["status"], "stopped") << r.dump();
    }
    if (r["id"] == follower) {
      EXPECT_NE(r["status"], "idle") << r.dump();
    }
  }
  {
    Db db(g.db_path());
    EXPECT_EQ(col(db.one("select state from vehicles where plate='E2E-E1'"), "state"), "stranded");
  }
  // The other pair finishes its job.
  const auto jb = api.wait_job(b, 400s);
  ASSERT_TRUE(jb.has_value());
  EXPECT_EQ(jb->state, "done") << jb->reason;
  const auto* sl = L.find_slot(jb->slot);
  ASSERT_NE(sl, nullptr);
  EXPECT_TRUE(car_at(g.sim_status(), "E2E-E2", sl->pose, "slot " + jb->slot));
  // The killed follower's wheels stop dead while the leader brakes the car
  // from transport speed, so the car may leave the follower's lifter and
  // touch the pair's own two robots (seen in some runs: both contacts at one
  // instant). Nothing else may be touched: no wall, pillar, other car or
  // other robot.
  const auto rep = g.stop();
  ASSERT_TRUE(g.final_report().has_value());
  for (const auto& c : rep.contacts) {
    const bool own = (c.a == "robot " + leader || c.a == "robot " + follower) && c.b == "car E2E-E1";
    EXPECT_TRUE(own) << "t=" << c.t << " " << c.a << " / " << c.b;
  }
  if (!rep.contacts.empty()) std::cout << "contacts of the carried car with its own pair: " << contacts_text(rep) << "\n";
}

namespace {

// One park in the demo garage with 25 % of `robot`'s outgoing partner-link
// datagrams dropped; checks the job, the car's placement and the drops.
void park_with_link_loss(const std::string& robot, const std::string& expected_role) {
  auto o = options("garages/demo.json", {"P1"});
  o.robot_args[robot] = {"--link-drop", "0.25", "--link-seed", "7"};
  launch::Garage g(o);
  const auto L = layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::int64_t id = arrive_and_park(g, "E2E-F1", "IN1");
  ASSERT_GT(id, 0);
  const auto j = api.wait_job(id, 300s);
  ASSERT_TRUE(j.has_value());
  // The nearer robot leads: for IN1 that is R2 (home H2), R1 follows.
  EXPECT_EQ(expected_role == "leader" ? j->leader : j->follower, robot);
  ASSERT_EQ(j->state, "done") << j->reason;
  const auto* sl = L.find_slot(j->slot);
  ASSERT_NE(sl, nullptr);
  EXPECT_TRUE(car_at(g.sim_status(), "E2E-F1", sl->pose, "slot " + j->slot));
  const auto rep = g.stop();
  EXPECT_EQ(rep.contacts.size(), 0u) << contacts_text(rep);
  // The loss really happened: the agent's end line counts its drops.
  long sent = 0, dropped = 0;
  for (const auto& l : g.agent_lines(robot)) {
    const auto e = json::parse(l, nullptr, false);
    if (e.is_object() && e.value("event", "") == "end") {
      sent = e.value("link_sent", 0L);
      dropped = e.value("link_dropped", 0L);
    }
  }
  EXPECT_GT(dropped, (sent + dropped) / 6) << robot << ": " << dropped << " dropped, " << sent << " sent";
  std::cout << robot << " (" << expected_role << "): " << dropped << " of " << sent + dropped << " datagrams dropped\n";
}

}  // namespace

// 25 % of the leader's dx_fr datagrams to the follower are lost: the
// follower holds the last dx_fr and the car still ends within tolerance.
TEST(E2E, PacketLossLeaderToFollowerTheCarIsStillPlacedWithinTolerance) { park_with_link_loss("R2", "leader"); }

// The same loss on the follower's heartbeats to the leader. (It used to
// stop the leader with "link lost" at the very end of the transport: the
// follower completes on the leader's done flag and falls silent, and when
// its last heartbeat had been lost the leader's 200 ms ran out on its last
// tick; see GarageExecutor.QuarterOfTheFollowersHeartbeatsLost... .)
TEST(E2E, PacketLossFollowerToLeaderTheCarIsStillPlacedWithinTolerance) { park_with_link_loss("R1", "follower"); }
