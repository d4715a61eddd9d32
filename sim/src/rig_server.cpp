#include "icart/sim/rig_server.hpp"

#include "icart/hw/net.hpp"

#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace icart::sim {

namespace {

constexpr char kLogMagic[8] = {'I', 'C', 'R', 'I', 'G', 'L', 'O', 'G'};
constexpr std::uint32_t kLogVersion = 1;

std::array<double, 3> arr(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

Vec3 trueWrenchAtCar(const Rig& rig, int i) {
  const Vec3& pose = rig.base(i).pose();
  const Vec3 w = rig.trueWrench(i);
  const Vec2 fw = control::rotate(pose.z(), w.head<2>());
  return control::shiftWrench(Vec3(fw.x(), fw.y(), w.z()), pose.head<2>(), rig.assembly().pose().head<2>());
}

/// Separating-axis test of two oriented rectangles (centre pose, full size).
bool boxesOverlap(const Vec3& a, const Vec3& b, const Vec2& size) {
  const Vec2 h = 0.5 * size;
  const Vec2 d = b.head<2>() - a.head<2>();
  const Vec2 ax[4] = {{std::cos(a.z()), std::sin(a.z())}, {-std::sin(a.z()), std::cos(a.z())},
                      {std::cos(b.z()), std::sin(b.z())}, {-std::sin(b.z()), std::cos(b.z())}};
  for (const Vec2& n : ax) {
    const double ra = h.x() * std::abs(ax[0].dot(n)) + h.y() * std::abs(ax[1].dot(n));
    const double rb = h.x() * std::abs(ax[2].dot(n)) + h.y() * std::abs(ax[3].dot(n));
    if (std::abs(d.dot(n)) > ra + rb) return false;
  }
  return true;
}

struct Conn {
  hw::net::Fd fd;
  hw::FrameReader reader;
  std::string id;
  int robot = -1;
  bool alive = false;
  hw::Command last;
};

/// Polls a socket without blocking for up to spin_us, yielding the CPU in
/// between (on a 2-core machine the agents must get to run), before the
/// caller falls back to a blocking receive. Returns recv()'s result, or -1
/// with EAGAIN when nothing came within the spin.
ssize_t spinRecv(int fd, void* buf, std::size_t len, int spin_us) noexcept {
  if (spin_us <= 0) {
    errno = EAGAIN;
    return -1;
  }
  timespec t0{};
  ::clock_gettime(CLOCK_MONOTONIC, &t0);
  for (;;) {
    const ssize_t n = ::recv(fd, buf, len, MSG_DONTWAIT);
    if (n >= 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) return n;
    timespec now{};
    ::clock_gettime(CLOCK_MONOTONIC, &now);
    if ((now.tv_sec - t0.tv_sec) * 1000000L + (now.tv_nsec - t0.tv_nsec) / 1000 > spin_us) {
      errno = EAGAIN;
      return -1;
    }
    ::sched_yield();
  }
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::min<double>(static_cast<double>(v.size() - 1), p * static_cast<double>(v.size() - 1)));
  return v[i];
}

}  // namespace

std::vector<RigLogRecord> readRigLog(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error("cannot open rig log '" + path + "'");
  char magic[8];
  std::uint32_t version = 0, size = 0;
  std::vector<RigLogRecord> out;
  const bool ok = std::fread(magic, 1, 8, f) == 8 && std::memcmp(magic, kLogMagic, 8) == 0 &&
                  std::fread(&version, 4, 1, f) == 1 && std::fread(&size, 4, 1, f) == 1 && version == kLogVersion &&
                  size == sizeof(RigLogRecord);
  if (!ok) {
    std::fclose(f);
    throw std::runtime_error("'" + path + "' is not a rig log of version " + std::to_string(kLogVersion));
  }
  RigLogRecord r;
  while (std::fread(&r, sizeof r, 1, f) == 1) out.push_back(r);
  std::fclose(f);
  return out;
}

std::string reportJson(const RigReport& r) {
  nlohmann::ordered_json j;
  j["event"] = "end";
  j["ticks"] = r.ticks;
  j["final_car_pose"] = {r.final_car.x(), r.final_car.y(), r.final_car.z()};
  j["collisions"] = r.contacts.size();
  auto contacts = nlohmann::ordered_json::array();
  for (const auto& c : r.contacts) contacts.push_back({{"tick", c.tick}, {"what", c.what}});
  j["contacts"] = contacts;
  auto robots = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& rr = r.robots[i];
    nlohmann::ordered_json o;
    o["robot"] = i;
    o["id"] = rr.id;
    o["connected"] = rr.connected;
    o["final_base_pose"] = {r.final_base[i].x(), r.final_base[i].y(), r.final_base[i].z()};
    if (rr.lost_tick >= 0) o["lost_tick"] = rr.lost_tick;
    if (rr.stop_tick >= 0) {
      o["stop_cause"] = hw::stop_cause_name(rr.stop_cause);
      o["stop_tick"] = rr.stop_tick;
    }
    if (rr.still_tick >= 0) o["still_tick"] = rr.still_tick;
    robots.push_back(o);
  }
  j["robots"] = robots;
  j["wall_s"] = r.wall_s;
  if (r.rt_period_max_us > 0) {
    j["rt_period_p50_us"] = r.rt_period_p50_us;
    j["rt_period_p99_us"] = r.rt_period_p99_us;
    j["rt_period_max_us"] = r.rt_period_max_us;
  }
  return j.dump();
}

struct RigServer::Impl {
  RigServerOptions opt;
  hw::net::Fd listener;
  std::vector<std::unique_ptr<Conn>> conns;
  std::array<Conn*, 2> robot{nullptr, nullptr};
  std::FILE* log = nullptr;
  std::vector<char> log_buf;

  ~Impl() {
    if (log) std::fclose(log);
  }

  int bound() const { return (robot[0] ? 1 : 0) + (robot[1] ? 1 : 0); }

  // Reads what is available on a pending connection; handles Hello.
  void servicePending(Conn& c) {
    std::uint8_t buf[512];
    const ssize_t n = ::recv(c.fd.get(), buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      c.fd.reset();
      return;
    }
    if (n > 0) c.reader.feed(buf, static_cast<std::size_t>(n));
    hw::Frame f;
    for (;;) {
      const auto st = c.reader.next(f);
      if (st == hw::FrameReader::Status::kNeedMore) break;
      if (st != hw::FrameReader::Status::kFrame || f.type != hw::MsgType::kHello || c.robot >= 0) {
        std::fprintf(stderr, "icart-sim: dropping a connection: %s\n",
                     st == hw::FrameReader::Status::kFrame ? "expected one Hello" : hw::to_string(st).data());
        c.fd.reset();
        return;
      }
      c.id.assign(f.hello.robot_id.data(), ::strnlen(f.hello.robot_id.data(), f.hello.robot_id.size()));
      int want = f.hello.want_robot;
      if (want < 0 || want > 1 || robot[static_cast<std::size_t>(want)]) want = robot[0] ? 1 : 0;
      if (robot[static_cast<std::size_t>(want)] || want >= opt.agents) {
        std::fprintf(stderr, "icart-sim: no free robot for '%s'\n", c.id.c_str());
        c.fd.reset();
        return;
      }
      c.robot = want;
      c.alive = true;
      robot[static_cast<std::size_t>(want)] = &c;
    }
  }

  void acceptAgents() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(opt.connect_timeout_ms);
    while (bound() < opt.agents) {
      if (std::chrono::steady_clock::now() > deadline)
        throw std::runtime_error("only " + std::to_string(bound()) + " of " + std::to_string(opt.agents) +
                                 " agents connected in time");
      std::vector<pollfd> pf;
      pf.push_back({listener.get(), POLLIN, 0});
      for (auto& c : conns)
        if (c->fd && c->robot < 0) pf.push_back({c->fd.get(), POLLIN, 0});
      if (::poll(pf.data(), pf.size(), 50) < 0 && errno != EINTR) throw std::runtime_error("poll failed");
      if (pf[0].revents & POLLIN) {
        hw::net::Fd fd = hw::net::accept_tcp(listener.get());
        if (fd) {
          auto c = std::make_unique<Conn>();
          c->fd = std::move(fd);
          conns.push_back(std::move(c));
        }
      }
      for (auto& c : conns)
        if (c->fd && c->robot < 0) servicePending(*c);
      std::erase_if(conns, [](const auto& c) { return !c->fd; });
    }
  }

  void lose(Conn& c, std::uint64_t tick, RigReport& rep) {
    if (!c.alive) return;
    c.alive = false;
    c.fd.reset();
    rep.robots[static_cast<std::size_t>(c.robot)].lost_tick = static_cast<std::int64_t>(tick);
    std::fprintf(stderr, "icart-sim: robot %d (%s) lost at tick %llu\n", c.robot, c.id.c_str(),
                 static_cast<unsigned long long>(tick));
  }

  // Lockstep: blocks until Command{tick} arrives, or the agent is lost.
  bool awaitCommand(Conn& c, std::uint64_t tick) {
    hw::Frame f;
    for (;;) {
      const auto st = c.reader.next(f);
      if (st == hw::FrameReader::Status::kFrame) {
        if (f.type == hw::MsgType::kCommand && f.command.tick == tick) {
          c.last = f.command;
          return true;
        }
        continue;  // stale or other frames are ignored
      }
      if (st != hw::FrameReader::Status::kNeedMore) return false;
      ssize_t n = spinRecv(c.fd.get(), c.reader.space(), c.reader.space_size(), opt.spin_us);
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) n = ::recv(c.fd.get(), c.reader.space(), c.reader.space_size(), 0);
      if (n > 0) {
        c.reader.commit(static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      return false;  // closed, reset or timed out
    }
  }

  // Real time: takes every complete command that has arrived.
  bool drainCommands(Conn& c) {
    hw::Frame f;
    for (;;) {
      const ssize_t n = ::recv(c.fd.get(), c.reader.space(), c.reader.space_size(), MSG_DONTWAIT);
      if (n > 0) c.reader.commit(static_cast<std::size_t>(n));
      else if (n == 0) return false;
      else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return false;
      for (;;) {
        const auto st = c.reader.next(f);
        if (st == hw::FrameReader::Status::kNeedMore) break;
        if (st != hw::FrameReader::Status::kFrame) return false;
        if (f.type == hw::MsgType::kCommand) c.last = f.command;
      }
      if (n <= 0) return true;
    }
  }

  RigReport run() {
    RigReport rep;
    acceptAgents();
    Rig rig(opt.rig, opt.car_pose);
    for (std::size_t i = 0; i < 2; ++i) {
      if (!robot[i]) continue;
      rep.robots[i].id = robot[i]->id;
      rep.robots[i].connected = true;
      hw::Welcome w;
      w.robot = static_cast<std::uint32_t>(i);
      w.mode = opt.mode;
      w.dt = opt.dt;
      w.base_pose = arr(rig.base(static_cast<int>(i)).pose());
      w.ticks = opt.ticks;
      w.coupling_stiffness = arr(opt.rig.coupling.stiffness);
      hw::Buffer b;
      if (!hw::net::send_all(robot[i]->fd.get(), b.data(), hw::encode(w, b))) lose(*robot[i], 0, rep);
      if (robot[i]->fd) {
        if (opt.mode == hw::ClockMode::kLockstep) hw::net::set_recv_timeout(robot[i]->fd.get(), opt.agent_timeout_ms);
        else hw::net::set_non_blocking(robot[i]->fd.get(), true);
      }
    }
    if (!opt.log_path.empty()) {
      log = std::fopen(opt.log_path.c_str(), "wb");
      if (!log) throw std::runtime_error("cannot write log '" + opt.log_path + "'");
      log_buf.resize(1 << 20);
      std::setvbuf(log, log_buf.data(), _IOFBF, log_buf.size());
      const std::uint32_t hdr[2] = {kLogVersion, static_cast<std::uint32_t>(sizeof(RigLogRecord))};
      std::fwrite(kLogMagic, 1, 8, log);
      std::fwrite(hdr, 4, 2, log);
    }
    const bool rt = opt.mode == hw::ClockMode::kRealTime;
    std::vector<double> periods;
    if (rt) periods.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(opt.ticks ? opt.ticks : 600000, 10000000)));
    std::array<bool, 4> in_contact{};
    const auto wall0 = std::chrono::steady_clock::now();
    timespec next{};
    ::clock_gettime(CLOCK_MONOTONIC, &next);
    const long period_ns = std::lround(opt.dt * 1e9);
    timespec last_wake = next;
    std::uint64_t k = 0;
    for (; opt.ticks == 0 || k < opt.ticks; ++k) {
      if (rt) {
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1000000000L) {
          next.tv_nsec -= 1000000000L;
          ++next.tv_sec;
        }
        while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR) {
        }
        timespec now{};
        ::clock_gettime(CLOCK_MONOTONIC, &now);
        if (k > 0) {
          const double p = 1e-3 * (static_cast<double>(now.tv_sec - last_wake.tv_sec) * 1e9 +
                                   static_cast<double>(now.tv_nsec - last_wake.tv_nsec));
          if (periods.size() < periods.capacity()) periods.push_back(std::abs(p - opt.dt * 1e6));
        }
        last_wake = now;
      }
      // Sensors out.
      hw::Buffer b;
      int alive = 0;
      for (std::size_t i = 0; i < 2; ++i) {
        Conn* c = robot[i];
        if (!c || !c->alive) continue;
        hw::Sensor s;
        s.tick = k;
        s.t = static_cast<double>(k) * opt.dt;
        const auto& e = rig.encoders(static_cast<int>(i));
        s.steer = e.steer;
        s.wheel_rate = e.wheel_rate;
        s.wrench = arr(rig.sensorWrench(static_cast<int>(i)));
        s.flags = hw::kFlagLifted;
        if (!hw::net::send_all(c->fd.get(), b.data(), hw::encode(s, b))) lose(*c, k, rep);
        else ++alive;
      }
      if (alive == 0 && (opt.ticks == 0 || !rt)) break;
      // Commands in.
      for (std::size_t i = 0; i < 2; ++i) {
        Conn* c = robot[i];
        if (!c || !c->alive) continue;
        const bool ok = rt ? drainCommands(*c) : awaitCommand(*c, k);
        if (!ok) lose(*c, k, rep);
      }
      // Record and monitor (state at tick k, commands of tick k).
      RigLogRecord r;
      r.tick = k;
      r.t = static_cast<double>(k) * opt.dt;
      r.car = arr(rig.assembly().pose());
      for (std::size_t i = 0; i < 2; ++i) {
        const int ii = static_cast<int>(i);
        r.base[i] = arr(rig.base(ii).pose());
        r.wrench[i] = arr(trueWrenchAtCar(rig, ii));
        if (Conn* c = robot[i]) {
          r.estimate[i] = c->last.estimate;
          r.aux[i] = c->last.aux;
          r.dx_fr[i] = c->last.dx_fr;
          r.state[i] = c->last.state;
          r.cause[i] = c->last.cause;
          r.alive[i] = c->alive ? 1 : 0;
          RobotReport& rr = rep.robots[i];
          if (c->last.cause != 0 && rr.stop_tick < 0) {
            rr.stop_tick = static_cast<std::int64_t>(k);
            rr.stop_cause = c->last.cause;
          }
          if (rr.stop_tick >= 0 && rr.still_tick < 0 &&
              c->last.state == hw::kStateHolding)
            rr.still_tick = static_cast<std::int64_t>(k);
        }
      }
      if (log) std::fwrite(&r, sizeof r, 1, log);
      monitor(rig, k, in_contact, rep);
      // Actuate and step.
      for (std::size_t i = 0; i < 2; ++i) {
        const int ii = static_cast<int>(i);
        control::CasterState cmd;
        Conn* c = robot[i];
        if (c && c->alive) {
          cmd.steer = c->last.steer;
          cmd.wheel_rate = c->last.wheel_rate;
        } else {  // no agent: the drive stops its wheels where the casters point
          cmd.steer = rig.base(ii).casters().steer;
          cmd.wheel_rate = {0.0, 0.0};
        }
        rig.command(ii, cmd);
      }
      rig.step(opt.dt);
    }
    rep.ticks = k;
    rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    rep.final_car = rig.assembly().pose();
    rep.final_base = {rig.base(0).pose(), rig.base(1).pose()};
    for (Conn* c : robot) {
      if (!c || !c->alive) continue;
      hw::End e;
      e.tick = k;
      hw::Buffer b;
      if (rt) hw::net::set_non_blocking(c->fd.get(), false);
      (void)hw::net::send_all(c->fd.get(), b.data(), hw::encode(e, b));
    }
    if (log) {
      std::fclose(log);
      log = nullptr;
    }
    if (!periods.empty()) {
      rep.rt_period_p50_us = percentile(periods, 0.5);
      rep.rt_period_p99_us = percentile(periods, 0.99);
      rep.rt_period_max_us = *std::max_element(periods.begin(), periods.end());
    }
    return rep;
  }

  void monitor(const Rig& rig, std::uint64_t k, std::array<bool, 4>& in_contact, RigReport& rep) {
    auto edge = [&](std::size_t slot, bool now, const std::string& what) {
      if (now && !in_contact[slot]) rep.contacts.push_back({k, what});
      in_contact[slot] = now;
    };
    edge(0, boxesOverlap(rig.base(0).pose(), rig.base(1).pose(), opt.robot_size), "robot 0 and robot 1 overlap");
    for (std::size_t i = 0; i < 2; ++i) {
      const int ii = static_cast<int>(i);
      const Vec3 lifter = control::compose(rig.assembly().pose(), opt.rig.anchors[i]);
      const Vec3 d = control::compose(control::inverse(lifter), rig.base(ii).pose());
      const bool strike = d.head<2>().norm() > opt.coupling_travel_m || std::abs(d.z()) > opt.coupling_travel_rad;
      edge(1 + i, strike, "robot " + std::to_string(i) + " strikes the car (coupling over-travel)");
    }
    const bool finite = rig.assembly().pose().allFinite();
    edge(3, !finite, "simulation diverged");
  }
};

RigServer::RigServer(const RigServerOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.agents < 1 || options.agents > 2) throw std::invalid_argument("the rig takes 1 or 2 agents");
  if (!(options.dt > 0.0)) throw std::invalid_argument("dt must be positive");
  impl_->opt = options;
  impl_->listener = hw::net::listen_tcp(options.host, options.port);
}

RigServer::~RigServer() = default;

int RigServer::port() const noexcept { return hw::net::local_port(impl_->listener.get()); }

RigReport RigServer::run() { return impl_->run(); }

}  // namespace icart::sim
