// The whole chain on 127.0.0.1: icart-server, icart-sim --garage (lockstep)
// and two icart-agent in garage mode park a car from the entry bay and
// retrieve it to the exit bay; the simulator's own record says where the
// car is, that nothing touched and how close the robots came. The server
// runs on the robots' clock (--plan-clock robots): every step starts at its
// planned instant of simulated time, both robots on the same tick, so the
// outcome does not depend on how fast the machine runs the lockstep; the
// wall-clock waits below are hang guards only. Skipped if icart-server is
// not built.
#include "icart/layout/layout.hpp"
#include "icart/sim/net.hpp"
#include "icart/sim/process.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

namespace fs = std::filesystem;
using icart::sim::ChildProcess;
using nlohmann::json;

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
  auto fd = icart::sim::net::connectTcp("127.0.0.1", port, 5000);
  icart::sim::net::setRecvTimeout(fd.get(), 10000);
  const std::string line = req.dump() + "\n";
  if (!icart::sim::net::sendAll(fd.get(), line.data(), line.size())) return {};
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
json status(int control) {
  auto fd = icart::sim::net::connectTcp("127.0.0.1", control, 5000);
  icart::sim::net::setRecvTimeout(fd.get(), 5000);
  const std::string l = "{\"cmd\":\"status\"}\n";
  if (!icart::sim::net::sendAll(fd.get(), l.data(), l.size())) return {};
  std::string in;
  char buf[8192];
  while (in.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
    if (n <= 0) return {};
    in.append(buf, static_cast<std::size_t>(n));
  }
  return json::parse(in.substr(0, in.find('\n')), nullptr, false);
}
}  // namespace

void runParkRetrieve(bool cancel_in_transport) {
  if (!fs::exists(bin("icart-server"))) GTEST_SKIP() << "icart-server is not built";
  const fs::path dir = fs::temp_directory_path() /
                       ("icart-garage-job-" + std::to_string(::getpid()) + (cancel_in_transport ? "-cancel" : ""));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string db = (dir / "db.sqlite").string();
  for (const char* id : {"R1", "R2"}) {
    ChildProcess add({bin("icart-server"), "robot", "add", "--id", id, "--db", db, "--secret-file",
                      (dir / (std::string(id) + ".secret")).string()});
    ASSERT_EQ(add.wait(20000), 0);
  }
  std::string token;
  {
    ChildProcess t({bin("icart-server"), "token", "create", "--role", "operator", "--db", db});
    std::string line;
    while (t.readLine(line, 20000))
      if (line.rfind("icart_", 0) == 0) token = line;
    ASSERT_EQ(t.wait(20000), 0);
  }
  ASSERT_FALSE(token.empty());
  ChildProcess server({bin("icart-server"), "--garage", src("garages/demo.json"), "--db", db, "--bind", "127.0.0.1",
                       "--http", "0", "--tcp", "0", "--robots", "0", "--plan-clock", "robots",
                       // Liveness is judged on the wall clock: under load a
                       // lockstep agent may be starved for a moment.
                       "--heartbeat-timeout-ms", "10000"},
                      (dir / "server.err").string());
  int tcp = 0, robots = 0;
  {
    std::string line;
    const std::regex re("tcp=([0-9]+) robots=([0-9]+)");
    while (server.readLine(line, 20000)) {
      std::smatch m;
      if (std::regex_search(line, m, re)) {
        tcp = std::stoi(m[1]);
        robots = std::stoi(m[2]);
        break;
      }
    }
  }
  ASSERT_GT(robots, 0);
  // The server logs to stdout: keep reading it, or a full pipe would block it.
  std::thread server_reader([&server] { server.drain(600000); });
  struct Joiner {
    ChildProcess& p;
    std::thread& t;
    ~Joiner() {
      p.kill(SIGKILL);
      if (t.joinable()) t.join();
    }
  } join_server{server, server_reader};
  ChildProcess sim({bin("icart-sim"), "--garage", src("garages/demo.json"), "--car", "C1@IN1", "--status-every",
                    std::getenv("ICART_TEST_STATUS") ? std::getenv("ICART_TEST_STATUS") : "0"},
                   (dir / "sim.err").string());
  int port = 0, control = 0;
  {
    std::string line;
    while (sim.readLine(line, 10000)) {
      const auto j = json::parse(line, nullptr, false);
      if (j.is_object() && j.value("event", "") == "listening") {
        port = j["port"];
        control = j["control_port"];
        break;
      }
    }
  }
  ASSERT_GT(port, 0);
  std::thread sim_reader([&sim] { sim.drain(600000); });
  Joiner join_sim{sim, sim_reader};
  std::vector<std::unique_ptr<ChildProcess>> agents;
  for (const char* id : {"R1", "R2"})
    agents.push_back(std::make_unique<ChildProcess>(
        std::vector<std::string>{bin("icart-agent"), "--id", id, "--hardware", "sim://127.0.0.1:" + std::to_string(port),
                                 "--server", "127.0.0.1:" + std::to_string(robots), "--secret-file",
                                 (dir / (std::string(id) + ".secret")).string()},
        (dir / (std::string(id) + ".err")).string()));
  for (auto& a : agents) {
    std::string line;
    bool configured = false;
    while (!configured && a->readLine(line, 15000)) configured = line.find("configured") != std::string::npos;
    ASSERT_TRUE(configured);
  }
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
      json st = status(control);
      const auto guard = std::chrono::steady_clock::now() + std::chrono::seconds(120);
      while (st.value("tick", 0L) < tick && std::chrono::steady_clock::now() < guard) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        st = status(control);
      }
      return st;
    };
    const json now = status(control);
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

  sim.kill(SIGTERM);  // the simulator prints its record and exits
  sim_reader.join();
  std::string last;
  for (const auto& line : sim.lines()) {
    last = line;
    if (std::getenv("ICART_TEST_STATUS")) std::cout << line << "\n";
  }
  if (std::getenv("ICART_TEST_STATUS")) {  // the server's log of late steps and re-timing
    server.kill(SIGTERM);
    server_reader.join();
    for (const auto& line : server.lines())
      if (line.find("behind") != std::string::npos || line.find("re-timed") != std::string::npos) std::cout << line << "\n";
  }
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
