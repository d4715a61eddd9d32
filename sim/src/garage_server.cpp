#include "icart/sim/garage_server.hpp"

#include "icart/hw/net.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <time.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

namespace icart::sim {

namespace {

struct Agent {
  hw::net::Fd fd;
  hw::FrameReader reader;
  int robot = -1;
  bool welcomed = false;
  hw::Command last;
  bool have_command = false;
};

nlohmann::ordered_json pose(const Vec3& p) { return {p.x(), p.y(), p.z()}; }

}  // namespace

struct ControlConn {
  hw::net::Fd fd;
  std::string in;
};

struct GarageServer::Impl {
  GarageServerOptions opt;
  hw::net::Fd listener;
  hw::net::Fd control;
  std::vector<std::unique_ptr<ControlConn>> controls;
  GarageWorld world;
  std::vector<std::unique_ptr<Agent>> agents;
  std::vector<Agent*> by_robot;
  std::atomic<bool> stop{false};
  std::uint64_t tick = 0;
  int ever_connected = 0;

  explicit Impl(const GarageServerOptions& o) : opt(o), world(o.world) {
    by_robot.assign(static_cast<std::size_t>(world.robotCount()), nullptr);
  }

  void drop(Agent& a, const char* why) {
    if (a.robot >= 0) {
      by_robot[static_cast<std::size_t>(a.robot)] = nullptr;
      world.halt(a.robot);
      std::fprintf(stderr, "icart-sim: robot %s: agent gone (%s) at tick %llu\n", world.robotId(a.robot).c_str(), why,
                   static_cast<unsigned long long>(tick));
    }
    a.fd.reset();
  }

  // Accepts new connections and handles their Hello (non-blocking).
  void service(int wait_ms) {
    std::vector<pollfd> pf{{listener.get(), POLLIN, 0}};
    for (auto& a : agents)
      if (a->fd && !a->welcomed) pf.push_back({a->fd.get(), POLLIN, 0});
    if (::poll(pf.data(), pf.size(), wait_ms) <= 0) return;
    if (pf[0].revents & POLLIN) {
      hw::net::Fd fd = hw::net::accept_tcp(listener.get());
      if (fd) {
        auto a = std::make_unique<Agent>();
        a->fd = std::move(fd);
        agents.push_back(std::move(a));
      }
    }
    for (auto& ap : agents) {
      Agent& a = *ap;
      if (!a.fd || a.welcomed) continue;
      const ssize_t n = ::recv(a.fd.get(), a.reader.space(), a.reader.space_size(), MSG_DONTWAIT);
      if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        a.fd.reset();
        continue;
      }
      if (n > 0) a.reader.commit(static_cast<std::size_t>(n));
      hw::Frame f;
      const auto st = a.reader.next(f);
      if (st == hw::FrameReader::Status::kNeedMore) continue;
      if (st != hw::FrameReader::Status::kFrame || f.type != hw::MsgType::kHello) {
        a.fd.reset();
        continue;
      }
      const std::string id(f.hello.robot_id.data(), ::strnlen(f.hello.robot_id.data(), f.hello.robot_id.size()));
      const int r = world.robotIndex(id);
      if (r < 0 || by_robot[static_cast<std::size_t>(r)]) {
        std::fprintf(stderr, "icart-sim: refusing agent '%s' (%s)\n", id.c_str(), r < 0 ? "no such robot" : "robot taken");
        a.fd.reset();
        continue;
      }
      a.robot = r;
      by_robot[static_cast<std::size_t>(r)] = &a;
      hw::Welcome w;
      w.robot = static_cast<std::uint32_t>(r);
      w.mode = opt.mode;
      w.dt = opt.dt;
      const Vec3& p = world.basePose(r);
      w.base_pose = {p.x(), p.y(), p.z()};
      w.ticks = opt.ticks;
      const Vec3& k = opt.world.coupling.stiffness;
      w.coupling_stiffness = {k.x(), k.y(), k.z()};
      hw::Buffer b;
      if (!hw::net::send_all(a.fd.get(), b.data(), hw::encode(w, b))) {
        drop(a, "write failed");
        continue;
      }
      if (opt.mode == hw::ClockMode::kLockstep) hw::net::set_recv_timeout(a.fd.get(), opt.agent_timeout_ms);
      else hw::net::set_non_blocking(a.fd.get(), true);
      a.welcomed = true;
      ++ever_connected;
    }
    std::erase_if(agents, [](const auto& a) { return !a->fd; });
  }

  std::string handle(const std::string& line) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    nlohmann::ordered_json out;
    if (!j.is_object() || !j.contains("cmd") || !j["cmd"].is_string()) {
      out["ok"] = false;
      out["error"] = "expected a JSON object with a \"cmd\"";
      return out.dump();
    }
    const std::string cmd = j["cmd"];
    try {
      if (cmd == "status") {
        out = snapshot("status");
        out["ok"] = true;
      } else if (cmd == "place_car") {
        const std::string id = j.value("id", ""), at = j.value("at", "");
        if (id.empty() || at.empty()) throw std::invalid_argument("place_car needs \"id\" and \"at\"");
        CarPlacement c = parseCarPlacement(id + "@" + at, opt.world.layout);
        c.length = j.value("length_m", 0.0);
        c.width = j.value("width_m", 0.0);
        c.mass_kg = j.value("mass_kg", 0.0);
        world.addCar(c);
        out["ok"] = true;
      } else if (cmd == "remove_car") {
        world.removeCar(j.value("id", ""));
        out["ok"] = true;
      } else {
        throw std::invalid_argument("unknown cmd '" + cmd + "' (status, place_car, remove_car)");
      }
    } catch (const std::exception& e) {
      out = nlohmann::ordered_json{{"ok", false}, {"error", e.what()}};
    }
    return out.dump();
  }

  void serviceControl() {
    for (;;) {
      const int fd = ::accept4(control.get(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
      if (fd < 0) break;
      auto c = std::make_unique<ControlConn>();
      c->fd = hw::net::Fd(fd);
      controls.push_back(std::move(c));
    }
    for (auto& c : controls) {
      char buf[4096];
      for (;;) {
        const ssize_t n = ::recv(c->fd.get(), buf, sizeof buf, MSG_DONTWAIT);
        if (n > 0) {
          c->in.append(buf, static_cast<std::size_t>(n));
          continue;
        }
        if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) c->fd.reset();
        break;
      }
      if (!c->fd) continue;
      std::size_t nl;
      while ((nl = c->in.find('\n')) != std::string::npos) {
        const std::string reply = handle(c->in.substr(0, nl)) + "\n";
        c->in.erase(0, nl + 1);
        hw::net::set_non_blocking(c->fd.get(), false);
        const bool ok = hw::net::send_all(c->fd.get(), reply.data(), reply.size());
        hw::net::set_non_blocking(c->fd.get(), true);
        if (!ok) {
          c->fd.reset();
          break;
        }
      }
      if (c->fd && c->in.size() > 4096) c->fd.reset();
    }
    std::erase_if(controls, [](const auto& c) { return !c->fd; });
  }

  int connected() const {
    int n = 0;
    for (const Agent* a : by_robot) n += a ? 1 : 0;
    return n;
  }

  bool awaitCommand(Agent& a) {
    hw::Frame f;
    for (;;) {
      const auto st = a.reader.next(f);
      if (st == hw::FrameReader::Status::kFrame) {
        if (f.type == hw::MsgType::kCommand && f.command.tick == tick) {
          a.last = f.command;
          a.have_command = true;
          return true;
        }
        continue;
      }
      if (st != hw::FrameReader::Status::kNeedMore) return false;
      // Wait for the agent in short slices and answer the control channel in
      // between: a slow agent (a loaded machine) must not leave the control
      // channel's clients without an answer (the launcher gives up after
      // 10 s, well before it could see why: the contacts, the lost robot).
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(opt.agent_timeout_ms);
      for (;;) {
        pollfd p{a.fd.get(), POLLIN, 0};
        const int r = ::poll(&p, 1, kControlSliceMs);
        if (r > 0) break;
        if (r < 0 && errno != EINTR) return false;
        if (std::chrono::steady_clock::now() >= deadline) return false;  // timed out
        serviceControl();
      }
      const ssize_t n = ::recv(a.fd.get(), a.reader.space(), a.reader.space_size(), MSG_DONTWAIT);
      if (n > 0) a.reader.commit(static_cast<std::size_t>(n));
      else if (!(n < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK))) return false;
    }
  }
  /// How long awaitCommand() waits for an agent before it services the control channel (ms).
  static constexpr int kControlSliceMs = 50;

  bool drainCommands(Agent& a) {
    hw::Frame f;
    for (;;) {
      const ssize_t n = ::recv(a.fd.get(), a.reader.space(), a.reader.space_size(), MSG_DONTWAIT);
      if (n > 0) a.reader.commit(static_cast<std::size_t>(n));
      else if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) return false;
      for (;;) {
        const auto st = a.reader.next(f);
        if (st == hw::FrameReader::Status::kNeedMore) break;
        if (st != hw::FrameReader::Status::kFrame) return false;
        if (f.type == hw::MsgType::kCommand) {
          a.last = f.command;
          a.have_command = true;
        }
      }
      if (n <= 0) return true;
    }
  }

  nlohmann::ordered_json snapshot(const char* event) const {
    nlohmann::ordered_json j;
    j["event"] = event;
    j["tick"] = tick;
    j["t"] = static_cast<double>(tick) * opt.dt;
    auto robots = nlohmann::ordered_json::array();
    for (int r = 0; r < world.robotCount(); ++r)
      robots.push_back({{"id", world.robotId(r)},
                        {"pose", pose(world.basePose(r))},
                        {"lifted", world.lifted(r)},
                        {"casters", {world.encoders(r).steer[0], world.encoders(r).steer[1],
                                     world.encoders(r).wheel_rate[0], world.encoders(r).wheel_rate[1]}},
                        {"connected", by_robot[static_cast<std::size_t>(r)] != nullptr}});
    j["robots"] = robots;
    auto cars = nlohmann::ordered_json::array();
    for (int c = 0; c < world.carCount(); ++c)
      if (world.carPresent(c))
        cars.push_back({{"id", world.carId(c)}, {"pose", pose(world.carPose(c))}, {"carried", world.carCarried(c)}});
    j["cars"] = cars;
    j["collisions"] = world.contacts().size();
    const RobotClearance& rc = world.minRobotClearance();
    if (rc.m >= 0) j["min_robot_clearance"] = {{"m", rc.m}, {"t", rc.t}, {"a", rc.a}, {"b", rc.b}};
    const RobotClearance& cc = world.minCarriedClearance();
    if (cc.m >= 0) j["min_carried_clearance"] = {{"m", cc.m}, {"t", cc.t}, {"robot", cc.a}, {"car", cc.b}};
    return j;
  }

  void run(const std::function<void(const std::string&)>& line) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(opt.connect_timeout_ms);
    while (connected() < opt.wait_agents) {
      serviceControl();
      if (std::chrono::steady_clock::now() > deadline)
        throw std::runtime_error("only " + std::to_string(connected()) + " of " + std::to_string(opt.wait_agents) +
                                 " agents connected in time");
      service(50);
    }
    const bool rt = opt.mode == hw::ClockMode::kRealTime;
    const long status_ticks = opt.status_every_s > 0 ? std::max(1L, std::lround(opt.status_every_s / opt.dt)) : 0;
    timespec next{};
    ::clock_gettime(CLOCK_MONOTONIC, &next);
    const long period_ns = std::lround(opt.dt * 1e9);
    const auto wall0 = std::chrono::steady_clock::now();
    for (; !stop.load() && (opt.ticks == 0 || tick < opt.ticks); ++tick) {
      if (rt) {
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1000000000L) {
          next.tv_nsec -= 1000000000L;
          ++next.tv_sec;
        }
        while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR) {
        }
      }
      if (tick % 50 == 0) {
        service(0);  // late joiners
        serviceControl();
      }
      if (opt.ticks == 0 && connected() == 0) {
        if (ever_connected > 0) break;  // everyone has left
        if (!rt) {                      // open-ended lockstep: time stands still until an agent comes
          service(50);
          serviceControl();
          --tick;
          continue;
        }
      }
      hw::Buffer b;
      for (Agent* a : by_robot) {
        if (!a) continue;
        hw::Sensor s;
        s.tick = tick;
        s.t = static_cast<double>(tick) * opt.dt;
        const auto& e = world.encoders(a->robot);
        s.steer = e.steer;
        s.wheel_rate = e.wheel_rate;
        const Vec3& w = world.sensorWrench(a->robot);
        s.wrench = {w.x(), w.y(), w.z()};
        s.flags = world.lifted(a->robot) ? hw::kFlagLifted : 0u;
        if (PoseFix fix; world.poseFix(a->robot, fix)) {
          s.flags |= hw::kFlagPoseFix;
          s.fix_pose = {fix.pose.x(), fix.pose.y(), fix.pose.z()};
          s.fix_t = fix.measured_t;
        }
        if (!hw::net::send_all(a->fd.get(), b.data(), hw::encode(s, b))) drop(*a, "write failed");
      }
      for (Agent* a : by_robot) {
        if (!a) continue;
        if (!(rt ? drainCommands(*a) : awaitCommand(*a))) {
          drop(*a, "closed or timed out");
          continue;
        }
        if (a->have_command) {
          control::CasterState c;
          c.steer = a->last.steer;
          c.wheel_rate = a->last.wheel_rate;
          world.command(a->robot, c, a->last.lift);
        }
      }
      world.step(opt.dt);
      if (status_ticks > 0 && static_cast<long>(tick) % status_ticks == 0) line(snapshot("status").dump());
    }
    for (Agent* a : by_robot) {
      if (!a) continue;
      hw::End e;
      e.tick = tick;
      hw::Buffer b;
      if (rt) hw::net::set_non_blocking(a->fd.get(), false);
      (void)hw::net::send_all(a->fd.get(), b.data(), hw::encode(e, b));
    }
    auto rep = snapshot("end");
    auto contacts = nlohmann::ordered_json::array();
    for (const auto& c : world.contacts()) contacts.push_back({{"t", c.t}, {"a", c.a}, {"b", c.b}});
    rep["contacts"] = contacts;
    rep["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    line(rep.dump());
  }
};

GarageServer::GarageServer(const GarageServerOptions& options) : impl_(std::make_unique<Impl>(options)) {
  if (!(options.dt > 0.0)) throw std::invalid_argument("dt must be positive");
  impl_->listener = hw::net::listen_tcp(options.host, options.port);
  impl_->control = hw::net::listen_tcp(options.host, options.control_port);
  hw::net::set_non_blocking(impl_->control.get(), true);
}

GarageServer::~GarageServer() = default;
int GarageServer::port() const noexcept { return hw::net::local_port(impl_->listener.get()); }
int GarageServer::controlPort() const noexcept { return hw::net::local_port(impl_->control.get()); }
void GarageServer::run(const std::function<void(const std::string&)>& line) { impl_->run(line); }
void GarageServer::requestStop() noexcept { impl_->stop.store(true); }

}  // namespace icart::sim
