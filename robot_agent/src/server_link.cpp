#include "icart/robot_agent/server_link.hpp"

#include "icart/robot_agent/garage.hpp"

#include "icart/api/framing.hpp"
#include "icart/api/robot_protocol.hpp"
#include "icart/hw/net.hpp"

#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>

namespace icart::robot_agent {

namespace rp = api::robot;
using Clock = std::chrono::steady_clock;

struct ServerLink::Impl {
  hw::net::Fd fd;
  api::FrameDecoder decoder{1u << 20};
  std::thread thread;
  mutable std::mutex mu;  // guards stop_cause (I/O thread and reporting only, never the loop)
  std::string stop_cause;
  std::int64_t job_id = 0;
  hw::net::UdpPeer partner;
  PublishedState latest;  // the loop's newest snapshot, kept across sessions
  bool have_state = false;

  bool send(const rp::Message& m) {
    const std::string f = api::encode_frame(rp::encode(m));
    return hw::net::send_all(fd.get(), f.data(), f.size());
  }

  // Next message, waiting up to timeout_ms. nullopt on timeout; throws on a broken stream.
  std::optional<rp::Message> receive(int timeout_ms) {
    std::string payload;
    for (;;) {
      const auto st = decoder.next(payload);
      if (st == api::FrameDecoder::Status::frame) {
        auto m = rp::decode(payload);
        if (!m.ok()) throw std::runtime_error("bad message from the server: " + m.error.field + ": " + m.error.message);
        return std::move(*m.value);
      }
      if (st != api::FrameDecoder::Status::need_more)
        throw std::runtime_error("bad frame from the server: " + std::string(api::to_string(st)));
      pollfd pf{fd.get(), POLLIN, 0};
      const int r = ::poll(&pf, 1, timeout_ms);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return std::nullopt;
      char buf[8192];
      const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
      if (n <= 0) throw std::runtime_error("the server closed the connection");
      decoder.feed(buf, static_cast<std::size_t>(n));
    }
  }
};

ServerLink::ServerLink(ServerLinkOptions options) : impl_(std::make_unique<Impl>()), opt_(std::move(options)) {
  if (opt_.robot_id.empty()) throw std::invalid_argument("server link: empty robot id");
  if (opt_.secret.empty()) throw std::invalid_argument("server link: empty secret");
}

ServerLink::~ServerLink() { shutdown(); }

namespace {
// The server answered the authentication with a refusal (not a broken stream).
struct Refused : std::runtime_error {
  using std::runtime_error::runtime_error;
};
}  // namespace

void ServerLink::handshake(int connect_timeout_ms) {
  impl_->fd.reset();
  impl_->decoder = api::FrameDecoder{1u << 20};  // a fresh stream: no bytes of the old one
  impl_->fd = hw::net::connect_tcp(opt_.host, opt_.port, connect_timeout_ms);
  rp::Hello h;
  h.robot_id = opt_.robot_id;
  h.link_address = opt_.link_address;
  if (!impl_->send(h)) throw std::runtime_error("cannot send hello to the server");
  auto m = impl_->receive(opt_.connect_timeout_ms);
  const auto* c = m ? std::get_if<rp::Challenge>(&*m) : nullptr;
  if (!c) {
    const auto* r = m ? std::get_if<rp::AuthResult>(&*m) : nullptr;
    if (r) throw Refused("server did not send a challenge: " + r->reason);
    throw std::runtime_error("server did not send a challenge");
  }
  rp::AuthResponse a;
  a.mac = rp::challenge_mac(opt_.secret, opt_.robot_id, c->nonce);
  if (!impl_->send(a)) throw std::runtime_error("cannot send the auth response");
  m = impl_->receive(opt_.connect_timeout_ms);
  const auto* r = m ? std::get_if<rp::AuthResult>(&*m) : nullptr;
  if (!r) throw std::runtime_error("server did not answer the authentication");
  if (!r->ok) throw Refused("server refused the robot: " + r->reason);
  hb_interval_ms_ = r->heartbeat_interval_ms > 0 ? r->heartbeat_interval_ms : 500;
  hb_timeout_ms_ = r->heartbeat_timeout_ms > 0 ? r->heartbeat_timeout_ms : 2000;
}

void ServerLink::connect() {
  handshake(opt_.connect_timeout_ms);
  session_.store(1, std::memory_order_release);
}

void ServerLink::start() {
  if (!impl_->fd) throw std::logic_error("server link: start() before connect()");
  impl_->thread = std::thread([this] { run(); });
}

void ServerLink::shutdown() noexcept {
  quit_.store(true);
  if (impl_ && impl_->thread.joinable()) impl_->thread.join();
  if (impl_) impl_->fd.reset();
}

std::string ServerLink::stopCauseFromServer() const {
  std::lock_guard lk(impl_->mu);
  return impl_->stop_cause;
}

void ServerLink::run() noexcept {
  for (;;) {
    try {
      serve();  // returns only when asked to quit
      return;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "icart-agent: server lost: %s\n", e.what());
      lost_count_.fetch_add(1, std::memory_order_acq_rel);
      lost_.store(true, std::memory_order_release);
    }
    impl_->fd.reset();
    if (!opt_.reconnect || !reconnect()) return;
  }
}

// Between sessions: keep the loop's queues moving (the newest state for the
// first report of the next session; step events and telemetry of the lost
// session's steps are dropped, the next server re-plans those jobs).
void ServerLink::idleBetweenSessions() {
  PublishedState s;
  while (states_.pop(s)) {
    impl_->latest = s;
    impl_->have_state = true;
  }
  if (!executor_) return;
  StepEvent ev;
  while (executor_->popEvent(ev)) {
  }
  TelemetryPoint tp;
  while (executor_->popTelemetry(tp)) {
  }
}

bool ServerLink::reconnect() {
  std::minstd_rand rng(static_cast<std::uint32_t>(std::hash<std::string>{}(opt_.robot_id) ^
                                                  static_cast<std::size_t>(Clock::now().time_since_epoch().count())));
  std::uniform_real_distribution<double> jitter(0.8, 1.2);
  const int max_ms = std::max(opt_.backoff_max_ms, 1);
  int wait_ms = std::clamp(opt_.backoff_initial_ms, 1, max_ms);
  std::string last_error;
  for (int attempt = 1; !quit_.load(); ++attempt) {
    const auto until = Clock::now() + std::chrono::microseconds(static_cast<long>(1000.0 * wait_ms * jitter(rng)));
    while (!quit_.load() && Clock::now() < until) {
      idleBetweenSessions();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (quit_.load()) return false;
    idleBetweenSessions();
    try {
      handshake(0);  // one attempt; the back-off paces them
      idleBetweenSessions();
      const std::uint32_t n = session_.fetch_add(1, std::memory_order_acq_rel) + 1;
      lost_.store(false, std::memory_order_release);
      std::fprintf(stderr, "icart-agent: reconnected to the server (session %u, attempt %d)\n", n, attempt);
      return true;
    } catch (const Refused& e) {
      if (last_error != e.what()) std::fprintf(stderr, "icart-agent: reconnect: %s (retrying every %d ms)\n", e.what(), max_ms);
      last_error = e.what();
      wait_ms = max_ms;
    } catch (const std::exception& e) {
      if (last_error != e.what()) std::fprintf(stderr, "icart-agent: reconnect: %s (retrying)\n", e.what());
      last_error = e.what();
      wait_ms = std::min(max_ms, 2 * wait_ms);
    }
    impl_->fd.reset();
  }
  return false;
}

void ServerLink::serve() {
  {
    auto last_rx = Clock::now();
    auto next_hb = Clock::now();
    auto next_report = Clock::now();
    std::int64_t seq = 0;
    const std::uint32_t session = session_.load(std::memory_order_acquire);
    PublishedState& latest = impl_->latest;
    bool& have_state = impl_->have_state;
    bool reported_stop = false;
    AgentState last_mode = AgentState::kIdle;
    bool last_busy = false;
    double last_report_t = -1e300;
    // Transport telemetry, batched: up to 10 samples (0.5 s of the robot's
    // clock) or 0.5 s of wall time per message, sent before step events so
    // the last batch arrives while the step still runs.
    rp::Telemetry tele;
    auto tele_since = Clock::now();
    auto flush_telemetry = [&] {
      if (tele.samples.empty()) return;
      if (!impl_->send(tele)) throw std::runtime_error("cannot write to the server");
      tele.samples.clear();
    };
    while (!quit_.load()) {
      PublishedState s;
      while (states_.pop(s)) {
        latest = s;
        have_state = true;
      }
      const auto now = Clock::now();
      if (now >= next_hb) {
        if (!impl_->send(rp::Heartbeat{++seq, have_state ? latest.t : -1.0}))
          throw std::runtime_error("cannot write to the server");
        next_hb = now + std::chrono::milliseconds(hb_interval_ms_.load());
      }
      if (have_state && (now >= next_report || latest.state != last_mode || latest.busy != last_busy ||
                         latest.t >= last_report_t + 0.5)) {
        last_busy = latest.busy;
        last_report_t = latest.t;
        rp::StateReport r;
        r.pose = {latest.x, latest.y, latest.theta};
        if (executor_)
          // Holding after a stop, or with the lifter up outside a step (a
          // car from an ended job, e.g. before a server restart): stopped,
          // so that the server gives it no work until the car is seen to.
          r.mode = latest.busy ? rp::RobotMode::busy
                               : (latest.state == AgentState::kHolding || latest.lifted ? rp::RobotMode::stopped
                                                                                                 : rp::RobotMode::idle);
        else
          r.mode = latest.state == AgentState::kRunning || latest.state == AgentState::kIdle
                       ? (latest.state == AgentState::kIdle ? rp::RobotMode::idle : rp::RobotMode::busy)
                       : rp::RobotMode::stopped;
        r.lifted = latest.lifted;
        r.job_id = impl_->job_id;
        r.clock_s = latest.t;
        if (!impl_->send(r)) throw std::runtime_error("cannot write to the server");
        last_mode = latest.state;
        next_report = now + std::chrono::milliseconds(200);
      }
      if (executor_) {
        TelemetryPoint tp;
        while (executor_->popTelemetry(tp)) {
          if (tp.session != session) continue;  // a step of a lost session
          const std::string tsid(tp.step_id.data(), ::strnlen(tp.step_id.data(), tp.step_id.size()));
          if (!tele.samples.empty() && (tele.job_id != tp.job_id || tele.step_id != tsid)) flush_telemetry();
          if (tele.samples.empty()) tele_since = now;
          tele.job_id = tp.job_id;
          tele.step_id = tsid;
          tele.role = tp.role == Role::kLeader ? rp::Role::leader : rp::Role::follower;
          tele.samples.push_back({tp.t, tp.force.x(), tp.force.y(), tp.force.z(), tp.estimate.x(), tp.estimate.y(),
                                  tp.estimate.z()});
          if (tele.samples.size() >= 10) flush_telemetry();
        }
        if (now - tele_since >= std::chrono::milliseconds(500)) flush_telemetry();
        StepEvent ev;
        while (executor_->popEvent(ev)) {
          if (ev.session != session) continue;  // a step of a lost session: this server re-plans its job
          const std::string sid(ev.step_id.data(), ::strnlen(ev.step_id.data(), ev.step_id.size()));
          bool ok = true;
          if (ev.kind == StepEvent::kProgress) ok = impl_->send(rp::StepProgress{ev.job_id, sid, ev.fraction});
          else if (ev.kind == StepEvent::kCompleted) ok = impl_->send(rp::StepCompleted{ev.job_id, sid, ev.t});
          else {
            if (ev.cause != StopCause::kNone)
              ok = impl_->send(rp::Stopped{ev.job_id, std::string(to_string(ev.cause))});
            ok = ok && impl_->send(rp::StepFailed{ev.job_id, sid, std::string(ev.reason.data(), ::strnlen(ev.reason.data(), ev.reason.size()))});
          }
          if (!ok) throw std::runtime_error("cannot write to the server");
        }
      }
      if (have_state && latest.cause != StopCause::kNone && !reported_stop && !executor_) {
        rp::Stopped st;
        st.job_id = impl_->job_id;
        st.cause = std::string(to_string(latest.cause));
        if (!impl_->send(st)) throw std::runtime_error("cannot write to the server");
        reported_stop = true;
      }
      if (auto m = impl_->receive(20)) {
        last_rx = Clock::now();
        if (auto* stop = std::get_if<rp::Stop>(&*m)) {
          {
            std::lock_guard lk(impl_->mu);
            impl_->stop_cause = stop->cause;
          }
          cancel_.store(true, std::memory_order_release);
          cancel_pending_.store(true, std::memory_order_release);
        } else if (auto* role = std::get_if<rp::RoleAssign>(&*m)) {
          impl_->job_id = role->job_id;
          impl_->partner = {};
          try {
            const auto ep = hw::net::parse_endpoint(role->partner_link_address);
            impl_->partner = hw::net::make_peer(ep.host, ep.port);
          } catch (const std::exception& e) {
            std::fprintf(stderr, "icart-agent: partner link address '%s': %s\n", role->partner_link_address.c_str(), e.what());
          }
        } else if (auto* step = std::get_if<rp::StepAssign>(&*m); step && executor_) {
          std::string why;
          if (StepPlan* plan = executor_->acquire()) {
            plan->job_id = step->job_id;
            plan->session = session;
            plan->step_id = {};
            std::strncpy(plan->step_id.data(), step->step_id.c_str(), plan->step_id.size() - 1);
            switch (step->kind) {
              case rp::StepKind::approach: plan->kind = StepKind::kApproach; break;
              case rp::StepKind::dock: plan->kind = StepKind::kDock; break;
              case rp::StepKind::lift: plan->kind = StepKind::kLift; break;
              case rp::StepKind::transport: plan->kind = StepKind::kTransport; break;
              case rp::StepKind::lower: plan->kind = StepKind::kLower; break;
              case rp::StepKind::ret: plan->kind = StepKind::kReturn; break;
            }
            plan->role = step->role == rp::Role::leader ? Role::kLeader : Role::kFollower;
            plan->traj.clear();
            for (const auto& smp : step->trajectory)
              plan->traj.push_back({smp.t, smp.x, smp.y, smp.theta, smp.vx, smp.vy, smp.omega});
            plan->partner = impl_->partner;
            plan->start_s = step->start_s;
            plan->car_length = step->car.length_m;
            plan->car_width = step->car.width_m;
            plan->car_mass_kg = step->car.mass_kg;
            if (step->start_s >= 0 && have_state && latest.t > step->start_s)  // both robots may not start on one tick
              std::fprintf(stderr, "icart-agent: step %s arrived %.3f s after its start (clock %.3f)\n",
                           step->step_id.c_str(), latest.t - step->start_s, latest.t);
            try {
              if (plan->kind == StepKind::kTransport) {
                AgentParams p = executor_->params();
                p.base_in_car = Vec3(step->dock_offset.x, step->dock_offset.y, step->dock_offset.theta);
                executor_->prepare(*plan, p);
              } else {
                executor_->prepare(*plan, executor_->params());
              }
              executor_->submit(plan);
            } catch (const std::exception& e) {
              why = e.what();
              executor_->release(plan);
            }
          } else {
            why = "busy: too many steps queued";
          }
          if (!why.empty()) {
            rp::StepFailed f;
            f.job_id = step->job_id;
            f.step_id = step->step_id;
            f.reason = why;
            (void)impl_->send(f);
          }
        } else if (auto* refused = std::get_if<rp::StepAssign>(&*m)) {
          // An agent driving the paper's rig (no executor) has no garage to
          // drive through: it says so instead of pretending.
          rp::StepFailed f;
          f.job_id = refused->job_id;
          f.step_id = refused->step_id;
          f.reason = "this robot's hardware (the two-robot rig) cannot run garage steps";
          (void)impl_->send(f);
        }
      }
      if (Clock::now() - last_rx > std::chrono::milliseconds(hb_timeout_ms_.load()))
        throw std::runtime_error("the server went silent");
    }
  }
}

}  // namespace icart::robot_agent
