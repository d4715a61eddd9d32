#pragma once
// The three listeners: HTTP (Beast), the plain TCP NDJSON job interface, and
// the robot gateway. Each follows the Beast advanced server: a strand per
// session, a deadline on every read, bounded input, bounded write queues,
// every error_code handled; and each keeps its own budget of connections
// (docs/server.md "Hardening").
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "engine.hpp"
#include "event_hub.hpp"
#include "metrics.hpp"
#include "router.hpp"
#include "static_files.hpp"
#include "telemetry_writer.hpp"

namespace icart::server {

struct NetLimits {
  std::size_t max_connections = 1024;      ///< per listener, the reserve included
  std::size_t max_per_address = 64;        ///< per listener and client address
  std::size_t reserved_connections = 64;   ///< HTTP: the last slots, for /healthz and valid tokens
  std::size_t max_sse_streams = 256;       ///< event streams in all
  std::size_t max_sse_per_token = 16;      ///< event streams of one token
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

/// A connection that a newcomer may close to take its slot (while it waits
/// for a request or, on the robot port, has not authenticated).
class Evictable {
 public:
  virtual ~Evictable() = default;
  /// Thread-safe: closes the connection soon if it still waits under `key`.
  virtual void evict(std::uint64_t key) = 0;
};

/// A listener's open connections: how many in all and from each address, and
/// which of them wait (oldest first), so that at the cap the oldest waiting
/// one makes room for a newcomer instead of the newcomer being refused.
class ConnTable {
 public:
  enum class Admission { admitted, admitted_by_eviction, over_address_limit, full };
  ConnTable(std::size_t max_connections, std::size_t max_per_address)
      : max_(max_connections), per_address_(max_per_address) {}
  /// Counts a connection from `address` unless it is refused.
  Admission admit(const std::string& address);
  void release(const std::string& address);
  /// Marks a connection as waiting (evictable); returns its key (never 0).
  std::uint64_t wait(std::weak_ptr<Evictable> connection);
  void unwait(std::uint64_t key);
  std::size_t open() const;

 private:
  mutable std::mutex mu_;
  std::size_t max_, per_address_;
  std::size_t open_ = 0;
  std::unordered_map<std::string, std::size_t> by_address_;
  std::map<std::uint64_t, std::weak_ptr<Evictable>> waiting_;
  std::uint64_t next_key_ = 1;
};

/// Event streams in all and per token.
class SseTable {
 public:
  enum class Admission { admitted, too_many, too_many_for_token };
  SseTable(std::size_t max_streams, std::size_t max_per_token) : max_(max_streams), per_token_(max_per_token) {}
  Admission open(const std::string& token);
  void close(const std::string& token);

 private:
  std::mutex mu_;
  std::size_t max_, per_token_;
  std::size_t open_ = 0;
  std::unordered_map<std::string, std::size_t> by_token_;
};

/// Shared by every session of a listener.
struct ListenerCtx {
  ListenerCtx(Router& r, EventHub& h, Metrics& m, Engine& e, db::Store& s, NetLimits l, std::size_t index,
              std::shared_ptr<SseTable> streams)
      : router(r), hub(h), metrics(m), engine(e), store(s), limits(l), listener(index),
        conns(l.max_connections, l.max_per_address), sse(std::move(streams)) {}
  Router& router;
  EventHub& hub;
  Metrics& metrics;
  Engine& engine;
  db::Store& store;
  NetLimits limits;
  std::size_t listener;  ///< Metrics' listener index (kListenerHttp, ...)
  ConnTable conns;
  std::shared_ptr<SseTable> sse;  ///< the HTTP listener's event streams
  std::shared_ptr<const StaticFiles> web;  ///< the dashboard (HTTP listener); null = none
  std::shared_ptr<TelemetryWriter> telemetry;  ///< robot gateway: where transport telemetry goes
  std::atomic<bool> stopping{false};
};

/// Raises this process's soft limit of open files to its hard limit and
/// returns the limit now in force.
std::size_t raise_open_file_limit();

class Listener {
 public:
  enum class Kind : std::size_t { http = kListenerHttp, line = kListenerTcp, robots = kListenerRobots };
  Listener(boost::asio::io_context& io, Kind kind, const boost::asio::ip::tcp::endpoint& ep,
           std::shared_ptr<ListenerCtx> ctx);
  unsigned short port() const;
  void start();
  void stop();

 private:
  void do_accept();
  void on_accept(boost::asio::ip::tcp::socket s);
  void refuse(boost::asio::ip::tcp::socket& s, int status, const char* code, const char* message);
  void start_session(boost::asio::ip::tcp::socket s, std::string address);
  boost::asio::io_context& io_;
  Kind kind_;
  boost::asio::ip::tcp::acceptor acceptor_;
  std::shared_ptr<ListenerCtx> ctx_;
  boost::asio::steady_timer retry_;  ///< after a failed accept (out of file descriptors)
};

}  // namespace icart::server
