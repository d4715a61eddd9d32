#include "icart/server/server.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <spdlog/spdlog.h>

#include <condition_variable>
#include <filesystem>
#include <thread>

#include "auth.hpp"
#include "engine.hpp"
#include "garage_model.hpp"
#include "net.hpp"
#include "router.hpp"
#include "static_files.hpp"

namespace icart::server {
namespace asio = boost::asio;

struct Server::Impl {
  ServerOptions opt;
  GarageModel garage;
  std::unique_ptr<db::Store> store;
  std::shared_ptr<TelemetryWriter> telemetry;  ///< destroyed before the store
  std::unique_ptr<JobPlanner> planner;
  asio::io_context io{2};
  Metrics metrics;
  EventHub hub;
  JobCache cache;
  std::unique_ptr<Engine> engine;
  std::unique_ptr<TokenAuth> auth;
  std::unique_ptr<Router> router;
  std::shared_ptr<const StaticFiles> web;
  std::vector<std::unique_ptr<Listener>> listeners;
  std::vector<std::thread> threads;
  std::unique_ptr<asio::signal_set> signals;
  std::mutex mu;
  std::condition_variable cv;
  bool stop_requested = false;
  bool stopped = false;

  void shutdown() {
    if (stopped) return;
    stopped = true;
    spdlog::info("shutting down");
    for (auto& l : listeners) l->stop();
    for (auto& ctx : ctxs) ctx->stopping = true;
    engine->stop();  // the transaction in progress completes; waiting submissions get 503
    telemetry->stop();
    // Give queued responses a moment to go out, then stop the I/O threads.
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    io.stop();
    for (auto& t : threads) {
      if (t.joinable()) t.join();
    }
  }
  std::vector<std::shared_ptr<ListenerCtx>> ctxs;
};

namespace {

/// Files the process keeps open besides its connections: the database's
/// connections and their WAL and shm files, the log, the listeners, epoll and
/// the I/O threads' event fds, with room for the connections that eviction
/// lets in before the evicted ones have closed (docs/server.md "Hardening").
constexpr std::size_t kFilesBesideConnections = 64;

void check_connection_options(const ServerOptions& o) {
  auto positive = [](std::size_t v, const char* name) {
    if (v == 0) throw std::runtime_error(std::string(name) + " must be at least 1");
  };
  positive(o.max_connections, "--max-connections");
  positive(o.max_connections_per_address, "--max-connections-per-address");
  positive(o.max_sse_streams, "--max-sse-streams");
  positive(o.max_sse_per_token, "--max-sse-per-token");
  if (o.reserved_connections >= o.max_connections) {
    throw std::runtime_error("--reserved-connections (" + std::to_string(o.reserved_connections) +
                             ") must be below --max-connections (" + std::to_string(o.max_connections) + ")");
  }
  if (o.header_timeout.count() <= 0 || o.handshake_timeout.count() <= 0 || o.read_timeout.count() <= 0) {
    throw std::runtime_error("--header-timeout-ms, --handshake-timeout-ms and --read-timeout-ms must be positive");
  }
}

NetLimits net_limits(const ServerOptions& o) {
  NetLimits lim;
  lim.max_connections = o.max_connections;
  lim.max_per_address = o.max_connections_per_address;
  lim.reserved_connections = o.reserved_connections;
  lim.max_sse_streams = o.max_sse_streams;
  lim.max_sse_per_token = o.max_sse_per_token;
  lim.body_limit = o.body_limit;
  lim.header_timeout = o.header_timeout;
  lim.read_timeout = o.read_timeout;
  lim.handshake_timeout = o.handshake_timeout;
  lim.heartbeat_interval = o.heartbeat_interval;
  lim.heartbeat_timeout = o.heartbeat_timeout;
  return lim;
}

/// Three listeners of max_connections each need their file descriptors.
void ensure_open_file_limit(std::size_t max_connections) {
  const std::size_t limit = raise_open_file_limit();
  const std::size_t needed = kListeners * max_connections + kFilesBesideConnections;
  if (limit < needed) {
    spdlog::warn("open file limit {} is below the {} that {} listeners of {} connections need: accepts past it "
                 "fail (and are tried again every 100 ms)",
                 limit, needed, kListeners, max_connections);
  }
}

}  // namespace

Server::Server(ServerOptions options, PlannerFactory planner) : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  m.opt = std::move(options);
  check_connection_options(m.opt);
  m.garage = load_garage(m.opt.garage_file);
  m.store = std::make_unique<db::Store>(m.opt.db_path);
  m.store->sync_garage(m.garage.name, m.garage.slots, m.garage.bays);
  m.telemetry = std::make_shared<TelemetryWriter>(*m.store);
  m.planner = planner(m.garage.layout);
  EngineOptions eo;
  eo.plan_time_limit_s = m.opt.plan_time_limit_s;
  eo.park_max_wait = m.opt.park_max_wait;
  eo.dispatch_at_plan_time = m.opt.dispatch_at_plan_time;
  eo.robot_clock = m.opt.robot_clock;
  eo.replan_backoff = m.opt.replan_backoff;
  eo.replan_backoff_max = std::max(m.opt.replan_backoff, eo.replan_backoff_max);
  eo.replan_max_tries = m.opt.replan_max_tries;
  eo.replan_max_wait = m.opt.replan_max_wait;
  m.engine = std::make_unique<Engine>(m.io, *m.store, m.garage, *m.planner, m.hub, m.metrics, m.cache, eo);
  m.auth = std::make_unique<TokenAuth>(*m.store);
  m.router = std::make_unique<Router>(*m.store, m.garage, *m.engine, m.metrics, *m.auth, m.cache);
  m.web = std::make_shared<const StaticFiles>(m.opt.web_root);
  if (m.web->enabled()) spdlog::info("dashboard: serving {} at /", m.web->root());
  else spdlog::info("dashboard: none (no --web-root and no share/icart/dashboard beside bin/)");
}

Server::~Server() {
  if (impl_) {
    std::lock_guard lk(impl_->mu);
    if (!impl_->threads.empty()) impl_->shutdown();
  }
}

BoundPorts Server::start() {
  auto& m = *impl_;
  ensure_open_file_limit(m.opt.max_connections);
  m.engine->start();
  const NetLimits lim = net_limits(m.opt);
  auto streams = std::make_shared<SseTable>(lim.max_sse_streams, lim.max_sse_per_token);
  const auto addr = asio::ip::make_address(m.opt.bind);
  auto make = [&](Listener::Kind k, unsigned short port) {
    auto ctx = std::make_shared<ListenerCtx>(*m.router, m.hub, m.metrics, *m.engine, *m.store, lim,
                                             static_cast<std::size_t>(k), streams);
    if (k == Listener::Kind::http) ctx->web = m.web;
    if (k == Listener::Kind::robots) ctx->telemetry = m.telemetry;
    m.ctxs.push_back(ctx);
    m.listeners.push_back(std::make_unique<Listener>(m.io, k, asio::ip::tcp::endpoint(addr, port), ctx));
    return m.listeners.back()->port();
  };
  BoundPorts p;
  p.http = make(Listener::Kind::http, m.opt.http_port);
  p.tcp = make(Listener::Kind::line, m.opt.tcp_port);
  p.robots = make(Listener::Kind::robots, m.opt.robots_port);
  for (auto& l : m.listeners) l->start();
  m.signals = std::make_unique<asio::signal_set>(m.io, SIGINT, SIGTERM);
  m.signals->async_wait([this](const boost::system::error_code& ec, int sig) {
    if (ec) return;
    spdlog::info("signal {}", sig);
    stop();
  });
  for (int i = 0; i < std::max(1, m.opt.threads); ++i) {
    m.threads.emplace_back([&m] {
      for (;;) {
        try {
          m.io.run();
          return;
        } catch (const std::exception& e) {
          spdlog::error("I/O thread: {}", e.what());
        }
      }
    });
  }
  return p;
}

void Server::run() {
  auto& m = *impl_;
  {
    std::unique_lock lk(m.mu);
    m.cv.wait(lk, [&] { return m.stop_requested; });
    m.shutdown();
  }
}

void Server::stop() {
  std::lock_guard lk(impl_->mu);
  impl_->stop_requested = true;
  impl_->cv.notify_all();
}

std::string create_token(const std::string& db_path, const std::string& role, const std::string& label,
                         std::optional<std::int64_t> expires_in_s) {
  auto r = role_from(role);
  if (!r) throw std::runtime_error("unknown role '" + role + "' (viewer, operator or admin)");
  if (expires_in_s && !valid_lifetime(*expires_in_s)) {
    throw std::runtime_error("--expires-in must be 1 to " + std::to_string(kMaxTokenLifetimeS) + " s (10 years)");
  }
  db::Store store(db_path);
  return TokenAuth::create(store, *r, label, expires_in_s).token;
}

namespace {
/// An existing database (listing or revoking must not create one at a mistyped path).
std::unique_ptr<db::Store> open_existing(const std::string& db_path) {
  if (!std::filesystem::is_regular_file(db_path)) throw std::runtime_error("no database at " + db_path);
  return std::make_unique<db::Store>(db_path);
}
}  // namespace

std::vector<TokenInfo> list_tokens(const std::string& db_path) {
  std::vector<TokenInfo> out;
  for (const auto& t : open_existing(db_path)->tokens()) {
    out.push_back(TokenInfo{t.id, t.role, t.label, t.created_ms, t.expires_ms});
  }
  return out;
}

bool revoke_token(const std::string& db_path, std::int64_t id) {
  auto store = open_existing(db_path);
  bool gone = false;
  store->write([&](db::Tx& tx) { gone = tx.delete_token(id); });
  return gone;
}

void set_robot_secret(const std::string& db_path, const std::string& robot_id, const std::string& secret) {
  if (!api::robot::valid_robot_id(robot_id))
    throw std::runtime_error("robot id must be 1-64 of the characters A-Z a-z 0-9 . _ -");
  if (secret.size() < 16) throw std::runtime_error("a robot secret must have at least 16 characters");
  db::Store store(db_path);
  store.write([&](db::Tx& tx) { tx.put_robot_secret(robot_id, secret); });
}

}  // namespace icart::server
