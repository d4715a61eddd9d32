// The whole chain on 127.0.0.1, brought up by icart::launch: icart-server,
// icart-sim --garage (lockstep) and two icart-agent in garage mode park a
// car from the entry bay and retrieve it to the exit bay; the simulator's
// own record says where the car is, that nothing touched and how close the
// robots came. The server runs on the robots' clock (--plan-clock robots):
// every step starts at its planned instant of simulated time, both robots
// on the same tick, so the outcome does not depend on how fast the machine
// runs the lockstep; the wall-clock waits below are hang guards only.
// Skipped if icart-server is not built.
#include "icart/launch/garage.hpp"
#include "icart/layout/layout.hpp"
#include "icart/hw/net.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

namespace fs = std::filesystem;
namespace launch = icart::launch;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

constexpr double kMinRobotClearance = 0.10;  // m, footprint to footprint

std::string bin(const std::string& n) {
  const char* b = std::getenv("ICART_BIN_DIR");
  return std::string(b ? b : "build/bin") + "/" + n;
}
std::string src(const std::string& p) {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return std::string(s ? s : ".") + "/" + p;
}

// One NDJSON request on the server's plain TCP job port.
json request(int port, const json& req) {
  auto fd = icart::hw::net::connect_tcp("127.0.0.1", port, 5000);
  icart::hw::net::set_recv_timeout(fd.get(), 10000);
  const std::string line = req.dump() + "\n";
  if (!icart::hw::net::send_all(fd.get(), line.data(), line.size())) return {};
  std::string in;
  char buf[4096];
  while (in.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
    if (n <= 0) return {};
    in.append(buf, static_cast<std::size_t>(n));
  }
  return json::parse(in.substr(0, in.find('\n')), nullptr, false);
}

std::string waitJob(int port, const std::string& token, long id) {
  // A hang guard, not a speed target: under load a job takes 40-110 s of wall time.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
  std::string state;
  while (std::chrono::steady_clock::now() < deadline) {
    const json r = request(port, {{"id", 1}, {"token", token}, {"method", "GET"}, {"path", "/api/v1/jobs/" + std::to_string(id)}});
    if (r.is_object() && r.contains("body")) {
      const json& b = r["body"].contains("job") ? r["body"]["job"] : r["body"];
      state = b.value("state", "");
      if (state == "failed" || state == "cancelled") return state + ": " + b.value("reason", "");
      if (state == "done") return state;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return "timeout (last " + state + ")";
}

}  // namespace

void runParkRetrieve(bool cancel_in_transport);

TEST(GarageJob, ParkThenRetrieveThroughServerSimulatorAndAgents) { runParkRetrieve(false); }
TEST(GarageJob, CancelInTheMiddleOfATransportKeepsTheCarLiftedAndStill) { runParkRetrieve(true); }

namespace {
// The simulator's status through its control channel.
json status(const launch::Garage& g) { return json::parse(g.sim_command(R"({"cmd":"status"})"), nullptr, false); }
}  // namespace

void runParkRetrieve(bool cancel_in_transport) {
  if (!fs::exists(bin("icart-server"))) GTEST_SKIP() << "icart-server is not built";
  // icart::launch brings the garage up: the robots added to a fresh DB, an
  // operator token, icart-server on the robots' clock, icart-sim --garage in
  // lockstep with the car in IN1, and one icart-agent for R1 and for R2,
  // each configured and idle.
  launch::GarageOptions o;
  o.garage_file = src("garages/demo.json");
  o.pairs = {"P1"};
  o.remove_run_dir = std::getenv("ICART_TEST_KEEP") == nullptr;  // ICART_TEST_KEEP=1 keeps DB and logs
  // Liveness is judged on the wall clock: under load a lockstep agent may be
  // starved for a moment.
  o.server_args = {"--heartbeat-timeout-ms", "10000"};
  o.sim_args = {"--car", "C1@IN1", "--status-every", std::getenv("ICART_TEST_STATUS") ? std::getenv("ICART_TEST_STATUS") : "0"};
  launch::Garage g(o);
  const int tcp = g.tcp_port();
  const std::string& token = g.operator_token();
  const json park = request(tcp, {{"id", 1}, {"token", token}, {"method", "POST"}, {"path", "/api/v1/jobs"},
                                  {"body", {{"kind", "park"}, {"plate", "AB-123"}, {"car", {{"length_m", 5.0}, {"width_m", 1.9}}}, {"entry_bay", "IN1"}}}});
  ASSERT_EQ(park.value("status", 0), 201) << park.dump();
  if (cancel_in_transport) {
    const long id = park["body"]["id"];
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    std::string state;
    while (state != "transporting" && std::chrono::steady_clock::now() < deadline) {
      const json r = request(tcp, {{"id", 1}, {"token", token}, {"method", "GET"}, {"path", "/api/v1/jobs/" + std::to_string(id)}});
      const json& b = r["body"].contains("job") ? r["body"]["job"] : r["body"];
      state = b.value("state", "");
      if (state != "transporting") std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_EQ(state, "transporting");
    const json c = request(tcp, {{"id", 2}, {"token", token}, {"method", "POST"}, {"path", "/api/v1/jobs/" + std::to_string(id) + "/cancel"}, {"body", json::object()}});
    EXPECT_LT(c.value("status", 0), 300) << c.dump();
    const std::string end = waitJob(tcp, token, id);
    EXPECT_TRUE(end.rfind("cancelled", 0) == 0 || end.rfind("failed", 0) == 0) << end;
    // Both robots stop under control; the car stays up and comes to rest.
    // Judged in simulated time: 5 s after the job ended, then 1 s apart.
    auto status_after = [&](long tick) {
      json st = status(g);
      const auto guard = std::chrono::steady_clock::now() + std::chrono::seconds(120);
      while (st.value("tick", 0L) < tick && std::chrono::steady_clock::now() < guard) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        st = status(g);
      }
      return st;
    };
    const json now = status(g);
    const json a = status_after(now.value("tick", 0L) + 5000);
    const json b = status_after(a.value("tick", 0L) + 1000);
    ASSERT_TRUE(a.contains("cars") && b.contains("cars"));
    EXPECT_TRUE(b["cars"][0]["carried"].get<bool>()) << b.dump();
    EXPECT_NEAR(a["cars"][0]["pose"][0].get<double>(), b["cars"][0]["pose"][0].get<double>(), 1e-3);
    EXPECT_NEAR(a["cars"][0]["pose"][1].get<double>(), b["cars"][0]["pose"][1].get<double>(), 1e-3);
    EXPECT_GT(b["tick"].get<long>(), a["tick"].get<long>());  // time went on
    EXPECT_EQ(b["collisions"], 0);
    return;
  }
  EXPECT_EQ(waitJob(tcp, token, park["body"]["id"]), "done");
  const json job = request(tcp, {{"id", 2}, {"token", token}, {"method", "GET"}, {"path", "/api/v1/jobs/" + std::to_string(park["body"]["id"].get<long>())}});
  const json& jb = job["body"].contains("job") ? job["body"]["job"] : job["body"];
  const std::string slot = jb.value("slot", "");
  ASSERT_FALSE(slot.empty());

  const json retrieve = request(tcp, {{"id", 3}, {"token", token}, {"method", "POST"}, {"path", "/api/v1/jobs"},
                                      {"body", {{"kind", "retrieve"}, {"plate", "AB-123"}, {"exit_bay", "OUT1"}}}});
  ASSERT_EQ(retrieve.value("status", 0), 201) << retrieve.dump();
  EXPECT_EQ(waitJob(tcp, token, retrieve["body"]["id"]), "done");

  g.signal(launch::Proc::sim, SIGTERM);  // the simulator prints its record and exits
  (void)g.wait_exit(launch::Proc::sim, 60s);
  std::string last;
  for (const auto& line : g.lines(launch::Proc::sim)) {
    last = line;
    if (std::getenv("ICART_TEST_STATUS")) std::cout << line << "\n";
  }
  if (std::getenv("ICART_TEST_STATUS"))  // the server's log of late steps and re-timing
    for (const auto& line : g.lines(launch::Proc::server))
      if (line.find("behind") != std::string::npos || line.find("re-timed") != std::string::npos) std::cout << line << "\n";
  const json rep = json::parse(last, nullptr, false);
  ASSERT_TRUE(rep.is_object()) << last;
  // Nothing touched: no car, wall, pillar or robot.
  int other = 0;
  for (const auto& c : rep["contacts"]) {
    std::cout << "contact: " << c.dump() << "\n";
    ++other;
  }
  EXPECT_EQ(other, 0) << rep.dump();
  // The robots kept apart: the planner keeps reserved footprints 0.15 m
  // apart (docs/planner.md); tracking takes a few centimetres of that.
  ASSERT_TRUE(rep.contains("min_robot_clearance")) << rep.dump();
  const json& mc = rep["min_robot_clearance"];
  std::cout << "closest robots: " << mc.dump() << "\n";
  EXPECT_GE(mc["m"].get<double>(), kMinRobotClearance) << mc.dump();
  const auto L = icart::layout::load_layout(src("garages/demo.json"));
  const auto* out = L.find_bay("OUT1");
  const auto& car = rep["cars"][0]["pose"];
  EXPECT_NEAR(car[0].get<double>(), out->pose.x, 0.05);
  EXPECT_NEAR(car[1].get<double>(), out->pose.y, 0.05);
  EXPECT_NEAR(std::remainder(car[2].get<double>() - out->pose.theta, 2 * M_PI), 0.0, 2.0 * M_PI / 180.0);
  EXPECT_FALSE(rep["cars"][0]["carried"].get<bool>());
  std::cout << "parked in " << slot << ", retrieved to OUT1 at (" << car[0] << ", " << car[1] << ")\n";
}
