// Agents reconnect to a restarted server by themselves. A whole garage of
// real processes on 127.0.0.1 (icart::launch: icart-server on the robots'
// clock, icart-sim --garage in lockstep, one icart-agent per robot): the
// server is SIGKILLed in the middle of a job and started again on the same
// DB and ports. While it is away the agents stop under control and hold;
// then each one reconnects (back-off, Hello, challenge-response), reports
// its pose and state, and the server's restart recovery works from those
// reports. Waits are hang guards in wall time; nothing is asserted on how
// long anything takes.
#include "icart/launch/garage.hpp"
#include "icart/layout/layout.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

using namespace std::chrono_literals;
using nlohmann::json;
namespace launch = icart::launch;
using launch::wait_until;

namespace {

std::string source(const std::string& rel) {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return std::string(s ? s : ".") + "/" + rel;
}

std::string bin(const std::string& n) {
  const char* b = std::getenv("ICART_BIN_DIR");
  return std::string(b ? b : "build/bin") + "/" + n;
}

launch::GarageOptions options() {
  launch::GarageOptions o;
  o.garage_file = source("garages/demo.json");
  o.pairs = {"P1"};
  o.remove_run_dir = std::getenv("ICART_TEST_KEEP") == nullptr;
  // Liveness is judged on the wall clock: a starved lockstep agent may miss
  // 2 s of heartbeats on a loaded machine.
  o.server_args = {"--heartbeat-timeout-ms", "10000"};
  return o;
}

const launch::SimRobot* robot(const launch::SimStatus& s, const std::string& id) {
  for (const auto& r : s.robots)
    if (r.id == id) return &r;
  return nullptr;
}

// Nothing of the garage moves over at least 1 s of simulated time.
bool still(const launch::Garage& g) {
  return wait_until(
      [&] {
        const auto a = g.sim_status();
        launch::SimStatus b;
        const bool waited = wait_until(
            [&] {
              b = g.sim_status();
              return b.t > a.t + 1.0;
            },
            60s, 20ms);
        if (!waited) return false;
        double m = 0;
        for (const auto& ra : a.robots)
          if (const auto* rb = robot(b, ra.id)) m = std::max(m, std::hypot(ra.x - rb->x, ra.y - rb->y));
        for (const auto& ca : a.cars)
          if (const auto* cb = b.car(ca.id)) m = std::max(m, std::hypot(ca.x - cb->x, ca.y - cb->y));
        return m < 1e-3;
      },
      120s, 10ms);
}

// The agent printed an event with these fields.
bool printed(const launch::Garage& g, const std::string& id, const json& want) {
  for (const auto& l : g.agent_lines(id)) {
    const auto e = json::parse(l, nullptr, false);
    if (!e.is_object()) continue;
    bool all = true;
    for (const auto& [k, v] : want.items()) all = all && e.contains(k) && e[k] == v;
    if (all) return true;
  }
  return false;
}

// GET /api/v1/robots as id -> robot object.
std::map<std::string, json> server_robots(const launch::Garage& g) {
  std::map<std::string, json> out;
  const auto r = g.rest().request("GET", "/api/v1/robots");
  const auto j = json::parse(r.body, nullptr, false);
  if (j.is_object() && j.contains("robots"))
    for (const auto& x : j["robots"]) out[x.value("id", "")] = x;
  return out;
}

double pose_gap(const json& view, const launch::SimRobot& truth) {
  const json& p = view["pose"];
  const double x = p.is_array() ? p[0].get<double>() : p.value("x", 1e9);
  const double y = p.is_array() ? p[1].get<double>() : p.value("y", 1e9);
  return std::hypot(x - truth.x, y - truth.y);
}

// Kills the server, checks the agents stopped and hold, restarts it and
// waits until both agents have reconnected by themselves.
void kill_and_restart(launch::Garage& g) {
  g.signal(launch::Proc::server, SIGKILL);
  ASSERT_EQ(g.wait_exit(launch::Proc::server, 10s), 128 + SIGKILL);
  for (const auto& id : g.robots())
    ASSERT_TRUE(wait_until([&] { return printed(g, id, {{"event", "server_lost"}}); }, 60s)) << id;
  // Server lost: a controlled stop, then everything holds still.
  ASSERT_TRUE(still(g)) << "the garage did not come to rest without its server";
  for (const auto& id : g.robots()) EXPECT_TRUE(g.agent_alive(id)) << id;
  g.restart_server();
  for (const auto& id : g.robots())
    ASSERT_TRUE(wait_until([&] { return printed(g, id, {{"event", "authenticated"}, {"reconnected", true}}); }, 60s))
        << id << " did not reconnect";
}

// Drives a car into IN1 and submits its park: the job id, 0 on failure
// (the car or its park refused, with a test failure that says which).
std::int64_t park(const launch::Garage& g, const std::string& plate) {
  const auto sub = g.arrive_and_park(plate, "IN1", 4.6, 1.85);
  EXPECT_EQ(sub.status, 201) << sub.body;
  return sub.job ? sub.job->id : 0;
}

class AgentReconnect : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(bin("icart-server"))) GTEST_SKIP() << "icart-server is not built";
  }
};

}  // namespace

// Killed while the pair drives to the car: the robots stop along their
// paths and hold; after the restart they reconnect and report where they
// are, the job (re-queued by the restart) is planned again from there and
// done, with the car in its slot and nothing touched.
TEST_F(AgentReconnect, ServerKilledWhileApproachingAgentsReconnectAndTheJobIsReplannedAndDone) {
  launch::Garage g(options());
  const auto L = icart::layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::int64_t id = park(g, "RC-1");
  ASSERT_GT(id, 0);
  // Approaching, with both robots well on their way (0.3 m from home).
  const auto home = g.sim_status();
  ASSERT_TRUE(wait_until(
      [&] {
        const auto j = api.job(id);
        if (!j || j->state != "approaching") return false;
        const auto s = g.sim_status();
        for (const auto& r : g.robots()) {
          const auto *a = robot(home, r), *b = robot(s, r);
          if (!a || !b || std::hypot(a->x - b->x, a->y - b->y) < 0.3) return false;
        }
        return true;
      },
      300s, 10ms));
  kill_and_restart(g);
  // Each robot is back online with the pose it really has.
  ASSERT_TRUE(wait_until(
      [&] {
        const auto rs = server_robots(g);
        const auto s = g.sim_status();
        for (const auto& r : g.robots()) {
          const auto it = rs.find(r);
          const auto* t = robot(s, r);
          if (it == rs.end() || !t) return false;
          const std::string st = it->second.value("status", "");
          if (st == "offline" || st == "dead") return false;
          if (pose_gap(it->second, *t) > 0.05) return false;
        }
        return true;
      },
      60s));
  const auto end = api.wait_job(id, 400s);
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->state, "done") << end->reason;
  const auto rs = server_robots(g);
  for (const auto& r : g.robots()) EXPECT_NE(rs.count(r), 0u) << r;
  const auto* slot = L.find_slot(end->slot);
  ASSERT_NE(slot, nullptr) << end->slot;
  const auto s = g.sim_status();
  const auto* car = s.car("RC-1");
  ASSERT_NE(car, nullptr);
  EXPECT_LT(std::hypot(car->x - slot->pose.x, car->y - slot->pose.y), 0.05);
  EXPECT_LT(std::abs(std::remainder(car->theta - slot->pose.theta, 2 * M_PI)), 2.0 * M_PI / 180.0);
  EXPECT_FALSE(car->carried);
  // The job's history says it was re-planned after the restart.
  const auto h = json::parse(api.request("GET", "/api/v1/jobs/" + std::to_string(id)).body, nullptr, false);
  bool replanned = false;
  if (h.is_object() && h.contains("events"))
    for (const auto& e : h["events"]) replanned |= e.value("reason", "").find("restart") != std::string::npos;
  EXPECT_TRUE(replanned) << h.dump();
  const auto rep = g.stop();
  EXPECT_EQ(rep.contacts.size(), 0u);
  for (const auto& c : rep.contacts) std::cout << "contact t=" << c.t << " " << c.a << " / " << c.b << "\n";
  std::cout << "re-planned after the restart and parked in " << end->slot << "\n";
}

// Killed while the pair carries the car: both robots stop and hold the car
// lifted and still; after the restart they reconnect and report "stopped"
// with the lifter up (not idle: they must get no work), the job has failed
// and the car is stranded.
TEST_F(AgentReconnect, ServerKilledMidTransportThePairHoldsTheCarAndReportsStoppedAfterReconnecting) {
  launch::Garage g(options());
  const auto L = icart::layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::int64_t id = park(g, "RC-2");
  ASSERT_GT(id, 0);
  const auto* bay = L.find_bay("IN1");
  ASSERT_TRUE(wait_until(
      [&] {
        const auto j = api.job(id);
        if (!j || j->terminal()) return true;
        const auto s = g.sim_status();
        const auto* c = s.car("RC-2");
        return j->state == "transporting" && c && std::hypot(c->x - bay->pose.x, c->y - bay->pose.y) > 1.0;
      },
      300s, 10ms));
  const auto carried = api.job(id);
  ASSERT_TRUE(carried) << "the server did not answer for job " << id;
  ASSERT_EQ(carried->state, "transporting");
  kill_and_restart(g);
  const auto s = g.sim_status();
  ASSERT_NE(s.car("RC-2"), nullptr);
  EXPECT_TRUE(s.car("RC-2")->carried) << "the car was set down or dropped";
  for (const auto& r : g.robots()) {
    const auto* sr = robot(s, r);
    EXPECT_TRUE(sr != nullptr && sr->lifted) << r;
  }
  const auto end = api.wait_job(id, 60s);
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->state, "failed");
  // Reconnected, holding the car: reported stopped, at their true poses.
  ASSERT_TRUE(wait_until(
      [&] {
        const auto rs = server_robots(g);
        for (const auto& r : g.robots()) {
          const auto it = rs.find(r);
          const auto* sr = robot(s, r);
          if (it == rs.end() || !sr || it->second.value("status", "") != "stopped") return false;
          if (pose_gap(it->second, *sr) > 0.05) return false;
        }
        return true;
      },
      60s))
      << json(server_robots(g)).dump();
  const auto v = json::parse(api.request("GET", "/api/v1/vehicles/RC-2").body, nullptr, false);
  EXPECT_EQ(v.value("state", ""), "stranded") << v.dump();
  EXPECT_TRUE(still(g));
  const auto rep = g.stop();
  EXPECT_EQ(rep.contacts.size(), 0u);
  for (const auto& c : rep.contacts) std::cout << "contact t=" << c.t << " " << c.a << " / " << c.b << "\n";
}
