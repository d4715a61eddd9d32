// icart-agent: one robot's agent. It configures its hardware (the simulator
// at --hardware sim://HOST:PORT), then runs the 1 kHz control loop on its own
// thread (real-time safe: the loop only reads the hardware and the partner
// link, steps the controller and writes; events go to the main thread
// through a lock-free queue, and the main thread prints them as JSON lines).
#include "icart/robot_agent/agent.hpp"
#include "icart/robot_agent/config.hpp"
#include "icart/robot_agent/garage.hpp"
#include "icart/robot_agent/rt.hpp"
#include "icart/robot_agent/server_link.hpp"
#include "icart/hw/net.hpp"
#include "icart/settings/strict_json.hpp"

#include <CLI/CLI.hpp>
#include <signal.h>
#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <memory>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

namespace ra = icart::robot_agent;
namespace hw = icart::hw;

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void onSignal(int) { g_cancel.store(true); }

struct Event {
  enum Kind : std::uint8_t { kStop, kHardwareEnded, kHardwareLost } kind = kStop;
  std::uint64_t tick = 0;
  double t = 0.0;
  ra::StopCause cause = ra::StopCause::kNone;
  ra::StopCause peer_cause = ra::StopCause::kNone;
};

void emit(const nlohmann::ordered_json& j) { std::cout << j.dump() << std::endl; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"iCART robot agent: drives one robot's hardware with the paper's leader or follower controller."};
  std::string id = "R1", role = "leader", hardware, config_path, mode;
  std::string link_bind = "127.0.0.1:0", link_peer;
  int robot = -1;
  double link_rate = -1, link_drop = 0.0, link_silence_after = -1.0;
  int link_latency = 1;
  std::uint64_t link_seed = 1;
  ra::SafetyLimits safety;
  bool lock_memory = false, fifo = false;
  int lost_ms = 5000;
  double die_at = -1.0, cancel_at = -1.0;
  int spin_us = 300, spin_tail_us = 0;
  std::string server, secret_file;
  bool no_reconnect = false;
  int reconnect_initial_ms = 100, reconnect_max_ms = 2000;
  app.add_option("--id", id, "Robot id");
  app.add_option("--role", role, "leader | follower")->check(CLI::IsMember({"leader", "follower"}));
  app.add_option("--robot", robot, "Robot index in the simulator (default: 0 leader, 1 follower)");
  app.add_option("--server", server, "HOST:PORT of the server's robot gateway");
  app.add_option("--secret-file", secret_file, "File holding this robot's secret (first line)");
  app.add_flag("--no-reconnect", no_reconnect, "Do not reconnect to the server once it is lost");
  app.add_option("--reconnect-initial-ms", reconnect_initial_ms, "First back-off before reconnecting to a lost server [ms]")
      ->check(CLI::PositiveNumber);
  app.add_option("--reconnect-max-ms", reconnect_max_ms, "Longest back-off between reconnect attempts [ms]")
      ->check(CLI::PositiveNumber);
  app.add_option("--hardware", hardware, "sim://HOST:PORT of the simulated hardware")->required();
  app.add_option("--config", config_path, "Agent configuration: controller, robot, link, rig (docs/agent.md); defaults if not given");
  std::string gains = "by-mass";
  app.add_option("--gains", gains,
                 "by-mass (a transport's gains scaled to its car's mass and inertia) or tuned (the config's "
                 "gains for every car: for icart-sim --carriage cart)")
      ->check(CLI::IsMember({"tuned", "by-mass"}));
  app.add_option("--compensation", mode,
                 "off | on | improved | paper-sign (default: improved in garage mode, which removes the "
                 "shortfall a parked car would keep; on for the paper's rig)")
      ->check(CLI::IsMember({"off", "on", "improved", "paper-sign"}));
  app.add_option("--link-bind", link_bind, "HOST:PORT of this end of the partner link (port printed)");
  app.add_option("--link-peer", link_peer, "HOST:PORT of the partner (leader; the follower answers the sender)");
  app.add_option("--link-rate", link_rate, "dx_fr / heartbeat rate [Hz] (default: the config's, 50)");
  app.add_option("--link-latency-ticks", link_latency, "Follower: apply dx_fr this many ticks after it was sent (>= 1 for repeatable lockstep)");
  app.add_option("--link-timeout", safety.link_timeout, "Stop after the partner is silent this long [s]");
  app.add_option("--link-drop", link_drop, "Fault injection: drop each outgoing datagram with this probability");
  app.add_option("--link-seed", link_seed, "Seed of the drop generator");
  app.add_option("--link-silence-after", link_silence_after, "Fault injection: stop sending on the link after this time [s]");
  app.add_option("--max-force", safety.max_force, "Internal-force limit [N] (default: the config's robot.max_internal_force_N)");
  app.add_option("--max-tracking-error", safety.max_tracking_error, "Tracking-error limit [m]");
  app.add_option("--stop-decel", safety.decel, "Deceleration of a stop [m/s^2]");
  app.add_option("--hardware-timeout-ms", lost_ms, "Lockstep: the hardware is lost after this long without a frame");
  app.add_option("--die-at", die_at, "Fault injection: SIGKILL this agent at this time [s] (a crash)");
  app.add_option("--cancel-at", cancel_at, "Cancel at this time [s], as a server Stop would");
  app.add_option("--spin-us", spin_us, "Lockstep: poll this long (yielding) for the next tick before blocking");
  app.add_option("--rt-spin-tail-us", spin_tail_us, "Real time: sleep until this long before each deadline, then poll the clock");
  app.add_flag("--rt-lock-memory", lock_memory, "mlockall before the loop starts");
  app.add_flag("--rt-fifo", fifo, "Ask SCHED_FIFO for the loop thread");
  CLI11_PARSE(app, argc, argv);

  try {
    const auto cfg = config_path.empty()
                         ? ra::default_agent_config()
                         : ra::read_agent_config(icart::settings::read_text_file(config_path), config_path);
    // Garage mode: a server and no fixed role; the server assigns one per job.
    const bool garage_mode = !server.empty() && app.count("--role") == 0;
    const bool leader = role == "leader";
    ra::AgentParams p = ra::agent_params(cfg);
    p.role = leader ? ra::Role::kLeader : ra::Role::kFollower;
    // The garage sets cars down where their slot is: the mode without the
    // F / 2K shortfall (docs/control.md, "Beyond the paper").
    if (mode.empty()) mode = garage_mode ? "improved" : "on";
    p.controller.mode = icart::control::parse_compensation(mode);
    p.gains_follow_load = gains == "by-mass";
    const int want = robot >= 0 ? robot : (leader ? 0 : 1);
    if (link_rate > 0) p.link_rate = link_rate;
    p.link_latency_ticks = link_latency;
    if (app.count("--max-force") == 0) safety.max_force = cfg.max_internal_force;
    p.safety = safety;

    ra::PartnerLink link = [&] {
      const auto ep = icart::hw::net::parse_endpoint(link_bind);
      return ra::PartnerLink(ep.host, ep.port, link_drop, link_seed);
    }();
    if (!link_peer.empty()) {
      const auto ep = icart::hw::net::parse_endpoint(link_peer);
      link.setPeer(ep.host, ep.port);
    }
    emit({{"event", "link"}, {"port", link.port()}});

    std::unique_ptr<ra::ServerLink> server_link;
    if (!server.empty()) {
      if (secret_file.empty()) throw std::runtime_error("--server needs --secret-file");
      std::ifstream sf(secret_file);
      std::string secret;
      if (!sf || !std::getline(sf, secret) || secret.empty()) throw std::runtime_error("cannot read a secret from " + secret_file);
      const auto sep = icart::hw::net::parse_endpoint(server);
      ra::ServerLinkOptions so;
      so.host = sep.host;
      so.port = sep.port;
      so.robot_id = id;
      so.secret = secret;
      so.link_address = "127.0.0.1:" + std::to_string(link.port());
      so.reconnect = !no_reconnect;
      so.backoff_initial_ms = reconnect_initial_ms;
      so.backoff_max_ms = std::max(reconnect_max_ms, reconnect_initial_ms);
      server_link = std::make_unique<ra::ServerLink>(so);
      server_link->connect();
      emit({{"event", "authenticated"}, {"id", id}, {"heartbeat_interval_ms", server_link->heartbeatIntervalMs()},
            {"heartbeat_timeout_ms", server_link->heartbeatTimeoutMs()}});
    }

    const auto hw_ep = icart::hw::net::parse_endpoint(hardware);
    auto hardware_if = ra::makeSimHardware(hw_ep.host, hw_ep.port, id, want, 10000, lost_ms, spin_us);
    ra::HardwareInfo info;
    if (hardware_if->configure(info) != ra::HwStatus::kOk) throw std::runtime_error("hardware refused configuration");
    // Rig: robot 0 or 1 of the paper's rig, each with its anchor on the car.
    // Garage: any robot of the layout (index = its place in the garage file);
    // the car-frame anchor then comes per job with the transport's dock offset.
    if (info.robot < 0 || (!garage_mode && info.robot > 1)) throw std::runtime_error("hardware gave an unknown robot index");
    p.base_in_car = cfg.rig_anchors[static_cast<std::size_t>(std::min(info.robot, 1))];
    if (std::abs(info.dt - p.controller.dt) > 1e-12) throw std::runtime_error("hardware period differs from the config's");
    if (info.coupling_stiffness.minCoeff() > 0) p.coupling_stiffness = info.coupling_stiffness;

    const icart::control::QuinticMove move(icart::control::Vec3::Zero(), cfg.rig_move, cfg.rig_move_time, cfg.rig_start_time);
    const ra::QuinticReference reference(move);
    ra::AgentCore core(p, info.base_pose, leader ? &reference : nullptr);
    std::unique_ptr<ra::GarageExecutor> exec;
    if (garage_mode) {
      exec = std::make_unique<ra::GarageExecutor>(p, info.base_pose);
      server_link->setExecutor(exec.get());
    }
    emit({{"event", "configured"}, {"id", id}, {"robot", info.robot}, {"role", garage_mode ? "per job" : role},
          {"lockstep", info.lockstep}});

    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);

    ra::SpscQueue<Event, 64> events;
    std::atomic<bool> done{false};
    std::vector<std::int64_t> late_ns;
    late_ns.reserve(info.lockstep ? 0 : 3'600'000);
    ra::RtSetupResult rt;
    std::uint64_t ticks_run = 0;
    const long die_tick = die_at >= 0 ? std::lround(die_at / p.controller.dt) : -1;
    const long cancel_tick = cancel_at >= 0 ? std::lround(cancel_at / p.controller.dt) : -1;
    const long silence_tick = link_silence_after >= 0 ? std::lround(link_silence_after / p.controller.dt) : -1;

    if (server_link) server_link->start();
    std::thread loop([&] {
      if (lock_memory || fifo) rt = ra::rtSetup(lock_memory, fifo);
      ra::PeriodicClock clock(info.dt, spin_tail_us);
      ra::TickInput in;
      std::uint64_t own_tick = 0;
      bool have_sample = false;
      for (;; ++own_tick) {
        if (!info.lockstep) {
          const std::int64_t late = clock.wait();
          if (late_ns.size() < late_ns.capacity()) late_ns.push_back(late);
        }
        const ra::HwStatus st = hardware_if->read(in.sensor);
        if (st == ra::HwStatus::kEnded || st == ra::HwStatus::kLost || st == ra::HwStatus::kError) {
          Event e;
          e.kind = st == ra::HwStatus::kEnded ? Event::kHardwareEnded : Event::kHardwareLost;
          e.tick = in.sensor.tick;
          (void)events.push(e);
          break;
        }
        if (st == ra::HwStatus::kOk) have_sample = true;
        if (!have_sample) continue;
        if (!info.lockstep) {  // the agent's own clock sets the period
          const double hw_t = in.sensor.t;
          in.sensor.tick = own_tick;
          in.sensor.t = static_cast<double>(own_tick) * info.dt;
          // A fix keeps its age, on the agent's clock.
          if (in.sensor.pose_fix) in.sensor.fix_t = in.sensor.t - (hw_t - in.sensor.fix_t);
        }
        if (die_tick >= 0 && static_cast<long>(in.sensor.tick) >= die_tick) ::kill(::getpid(), SIGKILL);
        in.n_link = 0;
        while (in.n_link < static_cast<int>(in.link.size()) && link.receive(in.link[static_cast<std::size_t>(in.n_link)]))
          ++in.n_link;
        if (server_link) {
          in.server_lost = server_link->serverLost();
          in.server_session = server_link->session();
          if (in.sensor.tick % 10 == 0) {
            const icart::control::Vec3 o = exec ? exec->pose() : core.frontEnd().odometry();
            ra::PublishedState ps;
            ps.tick = in.sensor.tick;
            ps.t = in.sensor.t;
            ps.x = o.x();
            ps.y = o.y();
            ps.theta = o.z();
            ps.state = exec ? exec->state() : core.state();
            ps.cause = exec ? exec->cause() : core.cause();
            ps.busy = exec && exec->busy();
            ps.lifted = in.sensor.lifted;
            server_link->publish(ps);
          }
        }
        in.cancel = g_cancel.load(std::memory_order_relaxed) ||
                    (server_link && (exec ? server_link->takeCancel() : server_link->cancelRequested())) ||
                    (cancel_tick >= 0 && static_cast<long>(in.sensor.tick) >= cancel_tick);
        if (exec) {  // garage mode: the executor runs the assigned steps
          const ra::HwStatus ws = hardware_if->write(exec->step(in, link));
          ++ticks_run;
          if (ws == ra::HwStatus::kLost || ws == ra::HwStatus::kError) {
            Event e;
            e.kind = Event::kHardwareLost;
            e.tick = in.sensor.tick;
            (void)events.push(e);
            break;
          }
          continue;
        }
        const ra::TickOutput out = core.step(in);
        const bool silenced = silence_tick >= 0 && static_cast<long>(in.sensor.tick) >= silence_tick;
        if (out.send_link && !silenced) (void)link.send(out.link);  // before the command: see docs/agent.md
        if (out.stopped_now) {
          Event e;
          e.tick = in.sensor.tick;
          e.t = in.sensor.t;
          e.cause = core.cause();
          e.peer_cause = core.peerCause();
          (void)events.push(e);
        }
        const ra::HwStatus ws = hardware_if->write(out.command);
        ++ticks_run;
        if (ws == ra::HwStatus::kLost || ws == ra::HwStatus::kError) {
          Event e;
          e.kind = Event::kHardwareLost;
          e.tick = in.sensor.tick;
          (void)events.push(e);
          break;
        }
      }
      done.store(true, std::memory_order_release);
    });

    int rc = 0;
    auto drain = [&] {
      Event e;
      while (events.pop(e)) {
        if (e.kind == Event::kStop) {
          nlohmann::ordered_json j{{"event", "stop"}, {"id", id}, {"cause", to_string(e.cause)}, {"tick", e.tick}, {"t", e.t}};
          if (e.cause == ra::StopCause::kPeerStopped) j["partner_cause"] = to_string(e.peer_cause);
          emit(j);
        } else if (e.kind == Event::kHardwareLost) {
          emit({{"event", "hardware_lost"}, {"id", id}, {"tick", e.tick}});
          rc = 3;
        }
      }
    };
    // The server link's sessions, as events: a loss, and each reconnect.
    std::uint32_t seen_session = server_link ? server_link->session() : 0, seen_lost = 0;
    auto watch_server = [&] {
      if (!server_link) return;
      const std::uint32_t lost = server_link->lostCount(), session = server_link->session();
      if (lost != seen_lost) {
        seen_lost = lost;
        emit({{"event", "server_lost"}, {"id", id}, {"count", lost}});
      }
      if (session != seen_session) {
        seen_session = session;
        emit({{"event", "authenticated"}, {"id", id}, {"session", session}, {"reconnected", true},
              {"heartbeat_interval_ms", server_link->heartbeatIntervalMs()},
              {"heartbeat_timeout_ms", server_link->heartbeatTimeoutMs()}});
      }
    };
    while (!done.load(std::memory_order_acquire)) {
      drain();
      watch_server();
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    loop.join();
    drain();
    std::string server_cause;
    if (server_link) {
      server_link->shutdown();
      server_cause = server_link->stopCauseFromServer();
    }
    nlohmann::ordered_json j{{"event", "end"},
                             {"id", id},
                             {"state", to_string(exec ? exec->state() : core.state())},
                             {"cause", to_string(exec ? exec->cause() : core.cause())},
                             {"ticks", ticks_run},
                             {"link_sent", link.sent()},
                             {"link_dropped", link.dropped()}};
    if (server_link) {
      j["server_lost"] = server_link->serverLost();
      if (!server_cause.empty()) j["server_stop_cause"] = server_cause;
    }
    if (lock_memory || fifo) {
      j["mlockall"] = rt.mlockall;
      j["sched_fifo"] = rt.sched_fifo;
      if (!rt.detail.empty()) j["rt_refused"] = rt.detail;
    }
    if (!late_ns.empty()) {
      std::vector<std::int64_t> v = late_ns;
      std::sort(v.begin(), v.end());
      j["wake_late_p50_us"] = 1e-3 * static_cast<double>(v[v.size() / 2]);
      j["wake_late_p99_us"] = 1e-3 * static_cast<double>(v[v.size() * 99 / 100]);
      j["wake_late_max_us"] = 1e-3 * static_cast<double>(v.back());
    }
    emit(j);
    return rc;
  } catch (const std::exception& e) {
    std::cerr << "icart-agent: " << e.what() << "\n";
    return 2;
  }
}
