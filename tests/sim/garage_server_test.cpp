// icart-sim --garage as a real process on 127.0.0.1: a client speaking the
// hardware protocol as robot R1 drives it into the west wall in lockstep,
// and the final report records the contact; an unknown robot is refused.
#include "icart/control/caster.hpp"
#include "icart/launch/child.hpp"
#include "icart/launch/garage.hpp"
#include "icart/sim/garage_world.hpp"
#include "icart/hw/protocol.hpp"
#include "icart/hw/net.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
namespace hw = icart::hw;
using icart::launch::Child;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

std::string bin() {
  const char* b = std::getenv("ICART_BIN_DIR");
  return std::string(b ? b : "build/bin") + "/icart-sim";
}
std::string garage() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return std::string(s ? s : ".") + "/garages/demo.json";
}

// icart-sim --garage started alone (icart::launch's Child: stdout and
// stderr in a directory of the test's own) and its printed ports.
class GarageServer : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("icart-garage-server-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    sim_ = Child();  // killed and reaped before its files go
    if (!std::getenv("ICART_TEST_KEEP")) fs::remove_all(dir_);
  }
  // Starts the simulator with these options; its ports (0 if it printed none).
  icart::launch::SimPorts start(std::vector<std::string> args) {
    args.insert(args.begin(), {bin(), "--garage", garage()});
    sim_ = Child("sim", args, (dir_ / "sim.out").string(), (dir_ / "sim.err").string());
    return icart::launch::wait_sim_listening(sim_, 10s).value_or(icart::launch::SimPorts{});
  }
  Child sim_;
  fs::path dir_;
};

bool next(int fd, hw::FrameReader& r, hw::Frame& f) {
  for (;;) {
    const auto st = r.next(f);
    if (st == hw::FrameReader::Status::kFrame) return true;
    if (st != hw::FrameReader::Status::kNeedMore) return false;
    const ssize_t n = ::recv(fd, r.space(), r.space_size(), 0);
    if (n <= 0) return false;
    r.commit(static_cast<std::size_t>(n));
  }
}

icart::hw::net::Fd hello(int port, const char* id, hw::FrameReader& r, hw::Frame& f) {
  auto fd = icart::hw::net::connect_tcp("127.0.0.1", port, 5000);
  icart::hw::net::set_recv_timeout(fd.get(), 10000);
  hw::Hello h;
  std::strncpy(h.robot_id.data(), id, h.robot_id.size() - 1);
  hw::Buffer b;
  EXPECT_TRUE(icart::hw::net::send_all(fd.get(), b.data(), hw::encode(h, b)));
  EXPECT_TRUE(next(fd.get(), r, f));
  return fd;
}

}  // namespace

TEST_F(GarageServer, LockstepClientDrivesIntoTheWallAndTheMonitorRecordsIt) {
  const int port = start({"--car", "C1@A01", "--agents", "1", "--ticks", "4000"}).port;
  ASSERT_GT(port, 0);
  hw::FrameReader r;
  hw::Frame f;
  auto fd = hello(port, "R1", r, f);
  ASSERT_EQ(f.type, hw::MsgType::kWelcome);
  EXPECT_EQ(f.welcome.robot, 0u);
  EXPECT_EQ(f.welcome.base_pose[0], 0.9);  // its home, H1
  // The robot's coupling calibration, which its agent needs.
  const icart::control::Vec3 k = icart::sim::GarageWorldOptions{}.coupling.stiffness;
  EXPECT_EQ(f.welcome.coupling_stiffness, (std::array<double, 3>{k.x(), k.y(), k.z()}));
  icart::control::CasterKinematics kin{icart::control::CasterGeometry{}};
  int ticks = 0;
  while (next(fd.get(), r, f) && f.type == hw::MsgType::kSensor) {
    const auto cmd = kin.inverse(icart::control::Vec3(0.0, 0.5, 0.0), f.sensor.steer);  // towards world -x
    hw::Command c;
    c.tick = f.sensor.tick;
    c.steer = cmd.steer;
    c.wheel_rate = cmd.wheel_rate;
    hw::Buffer b;
    ASSERT_TRUE(icart::hw::net::send_all(fd.get(), b.data(), hw::encode(c, b)));
    ++ticks;
  }
  EXPECT_EQ(f.type, hw::MsgType::kEnd);
  EXPECT_EQ(ticks, 4000);
  const int status = sim_.wait(10s);
  ASSERT_FALSE(sim_.lines().empty());
  const std::string last = sim_.lines().back();
  const json rep = json::parse(last);
  ASSERT_GE(rep["collisions"].get<int>(), 1) << last;
  EXPECT_EQ(rep["contacts"][0]["a"], "wall west");
  EXPECT_EQ(rep["contacts"][0]["b"], "robot R1");
  EXPECT_EQ(rep["cars"][0]["pose"][0], 11.7);  // the parked car did not move
  EXPECT_EQ(status, 0);
}

TEST_F(GarageServer, RefusesAnUnknownRobot) {
  const int port = start({}).port;  // open-ended: waits for agents
  ASSERT_GT(port, 0);
  hw::FrameReader r;
  hw::Frame f;
  auto fd = icart::hw::net::connect_tcp("127.0.0.1", port, 5000);
  icart::hw::net::set_recv_timeout(fd.get(), 5000);
  hw::Hello h;
  std::strncpy(h.robot_id.data(), "R99", h.robot_id.size() - 1);
  hw::Buffer b;
  ASSERT_TRUE(icart::hw::net::send_all(fd.get(), b.data(), hw::encode(h, b)));
  EXPECT_FALSE(next(fd.get(), r, f));  // closed without a Welcome
}

TEST_F(GarageServer, ControlChannelPlacesAndRemovesCars) {
  const int control = start({}).control_port;
  ASSERT_GT(control, 0);
  auto fd = icart::hw::net::connect_tcp("127.0.0.1", control, 5000);
  icart::hw::net::set_recv_timeout(fd.get(), 5000);
  std::string in;
  auto ask = [&](const std::string& req) {
    const std::string l = req + "\n";
    EXPECT_TRUE(icart::hw::net::send_all(fd.get(), l.data(), l.size()));
    char buf[8192];
    while (in.find('\n') == std::string::npos) {
      const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
      if (n <= 0) return json();
      in.append(buf, static_cast<std::size_t>(n));
    }
    const json j = json::parse(in.substr(0, in.find('\n')), nullptr, false);
    in.erase(0, in.find('\n') + 1);
    return j;
  };
  EXPECT_EQ(ask(R"({"cmd":"place_car","id":"C7","at":"IN1","length_m":4.5,"width_m":1.8})")["ok"], true);
  const json dup = ask(R"({"cmd":"place_car","id":"C7","at":"OUT1"})");
  EXPECT_EQ(dup["ok"], false);
  EXPECT_NE(dup["error"].get<std::string>().find("already"), std::string::npos);
  const json st = ask(R"({"cmd":"status"})");
  ASSERT_EQ(st["cars"].size(), 1u);
  EXPECT_EQ(st["cars"][0]["id"], "C7");
  EXPECT_EQ(st["cars"][0]["pose"][0], 5.0);
  EXPECT_EQ(ask(R"({"cmd":"remove_car","id":"C7"})")["ok"], true);
  EXPECT_EQ(ask(R"({"cmd":"status"})")["cars"].size(), 0u);
  EXPECT_EQ(ask(R"({"cmd":"fly"})")["ok"], false);
  EXPECT_EQ(ask("not json")["ok"], false);
}

// In lockstep the simulator waits for every agent's command each tick; while
// it waits for a slow agent it still answers the control channel (before,
// a client asking for the status got nothing until the agent answered or
// was dropped, which the launcher reported as "no answer on the
// simulator's control channel").
TEST_F(GarageServer, ControlChannelAnswersWhileWaitingForASlowAgent) {
  const auto [port, control] = start({"--agents", "1", "--agent-timeout-ms", "8000"});
  ASSERT_GT(port, 0);
  hw::FrameReader r;
  hw::Frame f;
  auto fd = hello(port, "R1", r, f);
  ASSERT_EQ(f.type, hw::MsgType::kWelcome);
  ASSERT_TRUE(next(fd.get(), r, f));  // the first tick's sensor, not answered
  ASSERT_EQ(f.type, hw::MsgType::kSensor);
  auto cfd = icart::hw::net::connect_tcp("127.0.0.1", control, 5000);
  icart::hw::net::set_recv_timeout(cfd.get(), 3000);  // well under the agent timeout
  const std::string req = "{\"cmd\":\"status\"}\n";
  ASSERT_TRUE(icart::hw::net::send_all(cfd.get(), req.data(), req.size()));
  std::string in;
  char buf[8192];
  while (in.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(cfd.get(), buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
  }
  ASSERT_NE(in.find('\n'), std::string::npos) << "no answer while the agent was slow";
  const json st = json::parse(in.substr(0, in.find('\n')), nullptr, false);
  EXPECT_EQ(st["ok"], true);
  EXPECT_EQ(st["tick"], 0);  // time stood still meanwhile (lockstep)
}
