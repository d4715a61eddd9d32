#pragma once
// The three listeners: HTTP (Beast), the plain TCP NDJSON job interface, and
// the robot gateway. Each follows the Beast advanced server: a strand per
// session, a timeout on every read, bounded input, bounded write queues,
// every error_code handled.
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include <atomic>
#include <chrono>
#include <memory>

#include "engine.hpp"
#include "event_hub.hpp"
#include "metrics.hpp"
#include "router.hpp"
#include "static_files.hpp"
#include "telemetry_writer.hpp"

namespace icart::server {

struct NetLimits {
  std::size_t max_connections = 1024;      ///< per listener
  std::size_t body_limit = 64 * 1024;      ///< HTTP body / TCP line bytes
  std::size_t header_limit = 8 * 1024;
  std::chrono::milliseconds header_timeout{10000};  ///< HTTP headers, from connect or the previous response
  std::chrono::milliseconds read_timeout{30000};    ///< HTTP body after its headers / TCP line
  std::chrono::milliseconds write_timeout{30000};
  std::size_t sse_queue = 4096;            ///< events buffered per slow SSE client
  std::chrono::milliseconds sse_ping{15000};
  std::chrono::milliseconds heartbeat_interval{500};
  std::chrono::milliseconds heartbeat_timeout{2000};
  std::chrono::milliseconds handshake_timeout{5000};  ///< robots: connect to auth_result, in all
  std::size_t robot_write_queue = 256;     ///< frames queued per robot
};

/// Shared by every session of a listener.
struct ListenerCtx {
  ListenerCtx(Router& r, EventHub& h, Metrics& m, Engine& e, db::Store& s, NetLimits l)
      : router(r), hub(h), metrics(m), engine(e), store(s), limits(l) {}
  Router& router;
  EventHub& hub;
  Metrics& metrics;
  Engine& engine;
  db::Store& store;
  NetLimits limits;
  std::shared_ptr<const StaticFiles> web;  ///< the dashboard (HTTP listener); null = none
  std::shared_ptr<TelemetryWriter> telemetry;  ///< robot gateway: where transport telemetry goes
  std::atomic<std::size_t> open{0};
  std::atomic<bool> stopping{false};
};

class Listener {
 public:
  enum class Kind { http, line, robots };
  Listener(boost::asio::io_context& io, Kind kind, const boost::asio::ip::tcp::endpoint& ep,
           std::shared_ptr<ListenerCtx> ctx);
  unsigned short port() const;
  void start();
  void stop();

 private:
  void do_accept();
  boost::asio::io_context& io_;
  Kind kind_;
  boost::asio::ip::tcp::acceptor acceptor_;
  std::shared_ptr<ListenerCtx> ctx_;
};

}  // namespace icart::server
