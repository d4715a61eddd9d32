#include "icart/sim/rig_launch.hpp"

#include "icart/sim/process.hpp"

#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace icart::sim {

namespace {

int waitPort(ChildProcess& p, const std::string& what, const char* event) {
  std::string line;
  while (p.readLine(line, 15000)) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_object() && j.value("event", "") == event && j.contains("port")) return j["port"].get<int>();
  }
  throw std::runtime_error(what + " did not announce its port");
}

}  // namespace

RigLaunchResult launchRig(const RigLaunch& l) {
  RigLaunchResult res;
  res.log_path = l.work_dir + "/sim.log";
  std::vector<std::string> sim_config, agent_config;
  if (!l.sim_config_path.empty()) sim_config = {"--config", l.sim_config_path};
  if (!l.agent_config_path.empty()) agent_config = {"--config", l.agent_config_path};

  std::vector<std::string> sa = {l.bin_dir + "/icart-sim", "--listen", "127.0.0.1:0", "--log", res.log_path,
                                 "--clock", l.lockstep ? "lockstep" : "realtime"};
  sa.insert(sa.end(), sim_config.begin(), sim_config.end());
  sa.insert(sa.end(), l.sim_args.begin(), l.sim_args.end());
  auto sim = std::make_unique<ChildProcess>(sa, l.work_dir + "/sim.err");
  const int port = waitPort(*sim, "icart-sim", "listening");
  const std::string hw = "sim://127.0.0.1:" + std::to_string(port);

  std::vector<std::string> fa = {l.bin_dir + "/icart-agent", "--id", "R2", "--role", "follower", "--hardware", hw,
                                 "--compensation", l.compensation};
  fa.insert(fa.end(), agent_config.begin(), agent_config.end());
  fa.insert(fa.end(), l.follower_args.begin(), l.follower_args.end());
  const auto t0 = std::chrono::steady_clock::now();
  auto follower = std::make_unique<ChildProcess>(fa, l.work_dir + "/follower.err");
  const int link_port = waitPort(*follower, "the follower", "link");

  std::vector<std::string> la = {l.bin_dir + "/icart-agent", "--id", "R1", "--role", "leader", "--hardware", hw,
                                 "--compensation", l.compensation, "--link-peer",
                                 "127.0.0.1:" + std::to_string(link_port)};
  la.insert(la.end(), agent_config.begin(), agent_config.end());
  la.insert(la.end(), l.leader_args.begin(), l.leader_args.end());
  auto leader = std::make_unique<ChildProcess>(la, l.work_dir + "/leader.err");

  sim->drain(l.timeout_ms);  // until the simulator closes its stdout (it has ended)
  res.sim_rc = sim->wait(l.timeout_ms);
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  leader->drain(5000);
  follower->drain(5000);
  res.leader_rc = leader->wait(5000);
  res.follower_rc = follower->wait(5000);
  res.sim_lines = sim->lines();
  res.leader_lines = leader->lines();
  res.follower_lines = follower->lines();
  for (auto it = res.sim_lines.rbegin(); it != res.sim_lines.rend(); ++it) {
    const auto j = nlohmann::json::parse(*it, nullptr, false);
    if (j.is_object() && j.value("event", "") == "end") {
      res.sim_report = *it;
      break;
    }
  }
  return res;  // the handles kill and reap whatever is left
}

}  // namespace icart::sim
