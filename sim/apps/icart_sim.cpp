// icart-sim: the simulated hardware as its own process.
//  * default: the paper's two-robot rig from an experiment config, served to
//    a leader and a follower agent (docs/sim.md);
//  * --garage FILE: every robot and car of a garage layout.
#include "icart/settings/strict_json.hpp"
#include "icart/sim/rig_config.hpp"
#include "icart/sim/garage_server.hpp"
#include "icart/hw/net.hpp"
#include "icart/sim/rig_server.hpp"

#include <CLI/CLI.hpp>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstring>
#include <iostream>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

namespace {
std::atomic<icart::sim::GarageServer*> g_garage{nullptr};
extern "C" void onSignal(int) {
  if (auto* g = g_garage.load()) g->requestStop();
  else std::_Exit(130);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Simulated iCART hardware: serves each robot's casters, encoders, lifter and force sensor to its agent."};
  std::string config_path, log_path, mode = "lockstep", listen = "127.0.0.1:0", garage;
  int agents = 2;
  double duration = -1.0;
  long ticks = -1;
  int agent_timeout_ms = 5000, connect_timeout_ms = 20000, spin_us = 0;
  std::vector<std::string> cars;
  double odo_bias = 0.0, odo_noise = 0.0, force_noise = 0.0, status_every = 0.0;
  std::uint64_t seed = 1;
  app.add_option("--config", config_path, "Rig configuration: run, car, assembly, robots, coupling, sensors (docs/experiment-config.md); defaults if not given");
  app.add_option("--garage", garage, "Simulate this garage layout instead of the paper's rig");
  app.add_option("--car", cars, "Garage: a car at start, ID@SLOT, ID@BAY or ID@x,y,heading_deg, optionally :LxW or :LxW:MASS (repeatable)");
  int control_port = 0;
  app.add_option("--control-port", control_port, "Garage: port of the NDJSON control channel (0: any; printed)");
  app.add_option("--odometry-bias", odo_bias, "Garage: relative wheel-encoder bias (drift) of every robot");
  app.add_option("--odometry-noise", odo_noise, "Garage: relative wheel-encoder noise of every robot");
  app.add_option("--force-noise", force_noise, "Garage: force sensor noise [N]");
  icart::sim::PoseFixParams fix;
  double fix_noise_deg = fix.noise_rad * 180.0 / 3.14159265358979323846;
  app.add_option("--pose-fix-rate", fix.rate_hz, "Garage: absolute pose fixes per second for each robot (0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--pose-fix-noise", fix.noise_m, "Garage: a fix's position noise, 1 sigma per axis [m]")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--pose-fix-noise-deg", fix_noise_deg, "Garage: a fix's heading noise, 1 sigma [deg]")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--pose-fix-latency", fix.latency_s, "Garage: from a fix's measurement to its delivery [s]")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  double rolling = icart::sim::CarriageParams{}.rolling_coefficient;
  app.add_option("--rolling-coefficient", rolling,
                 "Garage: rolling resistance of the lifters' load wheels, of the weight they carry")
      ->check(CLI::Range(0.0, 0.1));
  std::string carriage = "car";
  app.add_option("--carriage", carriage,
                 "Garage: car (each car's own mass, inertia and rolling friction) or cart (every car carried "
                 "as the paper's 146 kg rig)")
      ->check(CLI::IsMember({"cart", "car"}));
  app.add_option("--seed", seed, "Garage: noise seed");
  app.add_option("--status-every", status_every, "Garage: print a status line every this many simulated seconds");
  app.add_option("--clock", mode, "lockstep | realtime")->check(CLI::IsMember({"lockstep", "realtime"}));
  app.add_option("--listen", listen, "HOST:PORT to serve the robots' hardware on (port 0: any; printed)");
  app.add_option("--agents", agents, "Agents to wait for before the first tick (rig: 1 or 2; garage: 0..robots)");
  app.add_option("--duration", duration, "Simulated seconds to run (rig default: the config's duration; garage: until stopped)");
  app.add_option("--ticks", ticks, "Ticks to run (overrides --duration; 0: until every agent has gone)");
  app.add_option("--log", log_path, "Rig: binary per-tick log (see sim/include/icart/sim/rig_server.hpp)");
  app.add_option("--agent-timeout-ms", agent_timeout_ms, "Lockstep: wall time an agent may take to answer");
  app.add_option("--connect-timeout-ms", connect_timeout_ms, "Wall time to wait for the agents");
  app.add_option("--spin-us", spin_us, "Rig, lockstep: poll this long (yielding) for commands before blocking");
  bool rt_lock = false, rt_fifo = false;
  app.add_flag("--rt-lock-memory", rt_lock, "Real time: mlockall before running");
  app.add_flag("--rt-fifo", rt_fifo, "Real time: ask SCHED_FIFO (priority 80) for the simulation thread");
  CLI11_PARSE(app, argc, argv);
  if (rt_lock && ::mlockall(MCL_CURRENT | MCL_FUTURE) != 0) std::perror("icart-sim: mlockall");
  if (rt_fifo) {
    sched_param sp{};
    sp.sched_priority = 80;
    if (const int e = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &sp); e != 0)
      std::cerr << "icart-sim: SCHED_FIFO refused: " << std::strerror(e) << "\n";
  }
  try {
    const auto ep = icart::hw::net::parse_endpoint(listen);
    const auto clock = mode == "realtime" ? icart::hw::ClockMode::kRealTime : icart::hw::ClockMode::kLockstep;
    if (!garage.empty()) {
      icart::sim::GarageServerOptions o;
      o.world.layout = icart::layout::load_layout(garage);
      for (const auto& c : cars) o.world.cars.push_back(icart::sim::parseCarPlacement(c, o.world.layout));
      o.world.force_noise = force_noise;
      o.world.pose_fix = fix;
      o.world.pose_fix.noise_rad = fix_noise_deg * 3.14159265358979323846 / 180.0;
      o.world.carriage.rolling_coefficient = rolling;
      o.world.carriage.model = carriage == "car" ? icart::sim::CarriageParams::Model::kCar
                                                 : icart::sim::CarriageParams::Model::kPaperCart;
      o.world.seed = seed;
      if (odo_bias != 0.0 || odo_noise != 0.0)
        o.world.odometry.assign(o.world.layout.robots.size(), icart::sim::OdometryNoise{odo_noise, odo_bias, 0.0});
      o.ticks = ticks >= 0 ? static_cast<std::uint64_t>(ticks)
                           : (duration >= 0 ? static_cast<std::uint64_t>(std::lround(duration / o.dt)) : 0);
      o.mode = clock;
      o.wait_agents = app.count("--agents") ? agents : 0;
      o.host = ep.host;
      o.port = ep.port;
      o.connect_timeout_ms = connect_timeout_ms;
      o.agent_timeout_ms = agent_timeout_ms;
      o.status_every_s = status_every;
      o.control_port = control_port;
      icart::sim::GarageServer server(o);
      g_garage.store(&server);
      std::signal(SIGINT, onSignal);
      std::signal(SIGTERM, onSignal);
      std::cout << "{\"event\":\"listening\",\"host\":\"" << o.host << "\",\"port\":" << server.port()
                << ",\"control_port\":" << server.controlPort() << "}" << std::endl;
      server.run([](const std::string& line) { std::cout << line << std::endl; });
      g_garage.store(nullptr);
      return 0;
    }
    const auto cfg = config_path.empty()
                         ? icart::sim::default_rig_config()
                         : icart::sim::read_rig_config(icart::settings::read_text_file(config_path), config_path);
    icart::sim::RigServerOptions o;
    o.rig = cfg.rig;
    o.dt = 1.0 / cfg.control_rate;
    const double d = duration >= 0 ? duration : cfg.duration;
    o.ticks = ticks >= 0 ? static_cast<std::uint64_t>(ticks) : static_cast<std::uint64_t>(std::lround(d / o.dt)) + 1;
    o.mode = clock;
    if (agents < 1 || agents > 2) throw std::invalid_argument("the rig takes 1 or 2 agents");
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
