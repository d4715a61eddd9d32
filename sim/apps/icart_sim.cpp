// icart-sim: the simulated hardware as its own process. With --rig (the
// default) it simulates the paper's two-robot rig from an experiment config
// and serves each robot's hardware to one icart-agent over TCP.
#include "icart/experiment/config.hpp"
#include "icart/sim/net.hpp"
#include "icart/sim/rig_server.hpp"

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Simulated iCART hardware: serves each robot's casters, encoders and force sensor to its agent."};
  std::string config_path, log_path, mode = "lockstep", listen = "127.0.0.1:0";
  int agents = 2;
  double duration = -1.0;
  long ticks = -1;
  int agent_timeout_ms = 5000, connect_timeout_ms = 20000;
  app.add_option("--config", config_path, "Experiment configuration (rig, sensors, seed); defaults if not given");
  app.add_option("--clock", mode, "lockstep | realtime")->check(CLI::IsMember({"lockstep", "realtime"}));
  app.add_option("--listen", listen, "HOST:PORT to serve the robots' hardware on (port 0: any; printed)");
  app.add_option("--agents", agents, "Agents to wait for before the first tick (1 or 2)")->check(CLI::Range(1, 2));
  app.add_option("--duration", duration, "Simulated seconds to run (default: the config's duration)");
  app.add_option("--ticks", ticks, "Ticks to run (overrides --duration; 0: until every agent has gone)");
  app.add_option("--log", log_path, "Binary per-tick log (see sim/include/icart/sim/rig_server.hpp)");
  app.add_option("--agent-timeout-ms", agent_timeout_ms, "Lockstep: wall time an agent may take to answer");
  app.add_option("--connect-timeout-ms", connect_timeout_ms, "Wall time to wait for the agents");
  int spin_us = 0;
  app.add_option("--spin-us", spin_us, "Lockstep: poll this long (yielding) for commands before blocking");
  CLI11_PARSE(app, argc, argv);
  try {
    const auto cfg = config_path.empty() ? icart::experiment::defaultConfig() : icart::experiment::loadConfig(config_path);
    const auto ep = icart::sim::net::parseEndpoint(listen);
    icart::sim::RigServerOptions o;
    o.rig = cfg.rig;
    o.dt = 1.0 / cfg.control_rate;
    const double d = duration >= 0 ? duration : cfg.duration;
    o.ticks = ticks >= 0 ? static_cast<std::uint64_t>(ticks) : static_cast<std::uint64_t>(std::lround(d / o.dt)) + 1;
    o.mode = mode == "realtime" ? icart::sim::hw::ClockMode::kRealTime : icart::sim::hw::ClockMode::kLockstep;
    o.agents = agents;
    o.host = ep.host;
    o.port = ep.port;
    o.log_path = log_path;
    o.agent_timeout_ms = agent_timeout_ms;
    o.connect_timeout_ms = connect_timeout_ms;
    o.spin_us = spin_us;
    icart::sim::RigServer server(o);
    std::cout << "{\"event\":\"listening\",\"host\":\"" << o.host << "\",\"port\":" << server.port() << "}" << std::endl;
    const auto rep = server.run();
    std::cout << icart::sim::reportJson(rep) << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-sim: " << e.what() << "\n";
    return 2;
  }
}
