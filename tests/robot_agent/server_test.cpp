// icart-agent against the real icart-server's robot gateway, on 127.0.0.1:
// the challenge-response, a refused secret, and a lost server stopping the
// pair. The rig runs in lockstep; only the server's death is wall-clock.
#include "icart/sim/process.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using icart::sim::ChildProcess;
using nlohmann::json;

namespace {

std::string bin(const std::string& name) {
  const char* b = std::getenv("ICART_BIN_DIR");
  return std::string(b ? b : "build/bin") + "/" + name;
}

struct Garage {
  fs::path dir;
  std::unique_ptr<ChildProcess> server;
  int robots_port = 0;

  explicit Garage(const std::string& name) {
    dir = fs::temp_directory_path() / ("icart-agent-server-" + std::to_string(::getpid())) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string db = (dir / "db.sqlite").string();
    for (const char* id : {"R1", "R2"}) {
      ChildProcess add({bin("icart-server"), "robot", "add", "--id", id, "--db", db, "--secret-file",
                        (dir / (std::string(id) + ".secret")).string()});
      EXPECT_EQ(add.wait(20000), 0);
    }
    const std::string garage = (fs::path(std::getenv("ICART_SOURCE_DIR") ? std::getenv("ICART_SOURCE_DIR") : ".") /
                                "garages/demo.json").string();
    server = std::make_unique<ChildProcess>(
        std::vector<std::string>{bin("icart-server"), "--garage", garage, "--db", db, "--bind", "127.0.0.1", "--http",
                                 "0", "--tcp", "0", "--robots", "0"},
        (dir / "server.err").string());
    std::string line;
    const std::regex re("robots=([0-9]+)");
    while (server->readLine(line, 20000)) {
      std::smatch m;
      if (std::regex_search(line, m, re)) {
        robots_port = std::stoi(m[1]);
        break;
      }
    }
  }
};

int portOf(ChildProcess& p, const char* event) {
  std::string line;
  while (p.readLine(line, 15000)) {
    const auto j = json::parse(line, nullptr, false);
    if (j.is_object() && j.value("event", "") == event) return j.value("port", 0);
  }
  return 0;
}

json lastEvent(const ChildProcess& p, const char* event) {
  for (auto it = p.lines().rbegin(); it != p.lines().rend(); ++it) {
    const auto j = json::parse(*it, nullptr, false);
    if (j.is_object() && j.value("event", "") == event) return j;
  }
  return {};
}

}  // namespace

class AgentServer : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(bin("icart-server"))) GTEST_SKIP() << "icart-server is not built in " << bin("");
  }
};

TEST_F(AgentServer, LostServerStopsThePairWithItsCause) {
  Garage g("lost");
  ASSERT_GT(g.robots_port, 0);
  ChildProcess sim({bin("icart-sim"), "--duration", "60"}, (g.dir / "sim.err").string());
  const int port = portOf(sim, "listening");
  const std::string hw = "sim://127.0.0.1:" + std::to_string(port);
  const std::string srv = "127.0.0.1:" + std::to_string(g.robots_port);
  ChildProcess follower({bin("icart-agent"), "--id", "R2", "--role", "follower", "--hardware", hw, "--server", srv,
                         "--secret-file", (g.dir / "R2.secret").string()},
                        (g.dir / "follower.err").string());
  const int link = portOf(follower, "link");
  ChildProcess leader({bin("icart-agent"), "--id", "R1", "--role", "leader", "--hardware", hw, "--server", srv,
                       "--secret-file", (g.dir / "R1.secret").string(), "--link-peer",
                       "127.0.0.1:" + std::to_string(link)},
                      (g.dir / "leader.err").string());
  std::string line;
  bool authenticated = false;
  while (!authenticated && leader.readLine(line, 15000)) authenticated = line.find("authenticated") != std::string::npos;
  ASSERT_TRUE(authenticated);
  while (leader.readLine(line, 15000) && line.find("configured") == std::string::npos) {
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  g.server->kill(SIGKILL);
  leader.drain(60000);  // the run goes on until the simulator ends it
  follower.drain(30000);
  sim.drain(30000);
  const json le = lastEvent(leader, "end"), fe = lastEvent(follower, "end"), rep = lastEvent(sim, "end");
  EXPECT_EQ(le.value("cause", ""), "server lost") << le.dump();
  EXPECT_EQ(le.value("state", ""), "holding");
  EXPECT_TRUE(fe.value("cause", "") == "server lost" || fe.value("cause", "") == "partner stopped") << fe.dump();
  EXPECT_EQ(rep.value("collisions", -1), 0);
}

TEST_F(AgentServer, WrongSecretIsRefused) {
  Garage g("refused");
  ASSERT_GT(g.robots_port, 0);
  std::ofstream(g.dir / "wrong.secret") << "not-the-secret\n";
  ChildProcess sim({bin("icart-sim"), "--agents", "1", "--connect-timeout-ms", "3000"}, (g.dir / "sim.err").string());
  const int port = portOf(sim, "listening");
  ChildProcess agent({bin("icart-agent"), "--id", "R1", "--role", "follower", "--hardware",
                      "sim://127.0.0.1:" + std::to_string(port), "--server",
                      "127.0.0.1:" + std::to_string(g.robots_port), "--secret-file", (g.dir / "wrong.secret").string()},
                     (g.dir / "agent.err").string());
  EXPECT_EQ(agent.wait(20000), 2);
  std::ifstream err(g.dir / "agent.err");
  std::stringstream ss;
  ss << err.rdbuf();
  const std::string text = ss.str();
  EXPECT_NE(text.find("refused"), std::string::npos) << text;
}
