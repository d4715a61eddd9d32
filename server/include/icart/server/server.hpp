#pragma once
// icart-server as a library: the HTTP API, the plain TCP job interface and
// the robot gateway over one SQLite store, with the job engine between them.
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "icart/layout/layout.hpp"
#include "icart/server/job_planner.hpp"

namespace icart::server {

struct ServerOptions {
  std::string garage_file;
  std::string db_path;
  std::string bind = "127.0.0.1";
  unsigned short http_port = 8080;     ///< 0 picks a free port
  unsigned short tcp_port = 8081;
  unsigned short robots_port = 8082;
  int threads = 2;                     ///< network I/O threads
  /// Connection budgets and deadlines (docs/server.md "Hardening").
  std::size_t max_connections = 1024;             ///< per listener, the reserve included
  std::size_t max_connections_per_address = 64;   ///< per listener and client address
  std::size_t reserved_connections = 64;          ///< HTTP: the last slots, for /healthz and valid tokens
  std::size_t max_sse_streams = 256;              ///< event streams in all
  std::size_t max_sse_per_token = 16;             ///< event streams of one token
  std::size_t body_limit = 64 * 1024;
  std::chrono::milliseconds header_timeout{10000};     ///< HTTP headers, from connect or the previous response
  std::chrono::milliseconds handshake_timeout{5000};   ///< robots: connect to authenticated
  std::chrono::milliseconds read_timeout{30000};       ///< HTTP body after its headers, TCP line
  std::chrono::milliseconds heartbeat_interval{500};
  std::chrono::milliseconds heartbeat_timeout{2000};
  double plan_time_limit_s = 10.0;
  std::chrono::milliseconds park_max_wait{120000};
  bool dispatch_at_plan_time = true;   ///< see EngineOptions in docs/server.md
  bool robot_clock = false;            ///< plan clock = robots' reported clock_s
  /// A plan blocked by other jobs: first back-off (doubled each time, at most 30 s),
  /// how many blocked plans and how long before the job fails (EngineOptions and docs/server.md "Blocked plans").
  std::chrono::milliseconds replan_backoff{1000};
  int replan_max_tries = 20;
  std::chrono::milliseconds replan_max_wait{600000};
  /// The dashboard's folder, served at / on the HTTP port; "" serves none.
  std::string web_root;
};

struct BoundPorts {
  unsigned short http = 0, tcp = 0, robots = 0;
};

/// Makes the planner for a garage (production: make_planner_adapter).
using PlannerFactory = std::function<std::unique_ptr<JobPlanner>(const layout::Layout&)>;

struct PlannerAdapterOptions {
  /// Robots keep out of the bays they do not work in (planner::PlannerOptions).
  /// Off only for tests whose garage routes traffic through a bay.
  bool bays_for_cars = true;
  /// Time the plans keep for a lift (from both docked to the transport) and a
  /// lower (from the transport's end to the returns), s (planner::PlannerOptions).
  double lift_s = 2.0;
  double lower_s = 4.0;
};
/// The planner adapter over icart::planner.
std::unique_ptr<JobPlanner> make_planner_adapter(const layout::Layout& garage, const PlannerAdapterOptions& options = {});

class Server {
 public:
  /// Loads the garage, opens and migrates the DB, recovers unfinished jobs.
  /// Throws std::runtime_error with a message on bad configuration.
  Server(ServerOptions options, PlannerFactory planner);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds the listeners and starts the I/O threads; returns the ports.
  BoundPorts start();
  /// Blocks until SIGTERM/SIGINT or stop(); then shuts down cleanly: stops
  /// accepting, finishes the DB transaction in progress, joins the threads.
  void run();
  /// Thread-safe; makes run() return.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// <dir of the running executable>/../share/icart/dashboard if it exists
/// (the build tree and an installed prefix), else "".
std::string default_web_root();

/// `icart-server token create`: prints nothing, returns the new token.
/// expires_in_s: its lifetime (1 s to 10 years); nothing: it never expires.
std::string create_token(const std::string& db_path, const std::string& role, const std::string& label,
                         std::optional<std::int64_t> expires_in_s = std::nullopt);

/// A stored token as `icart-server token list` shows it: never its secret nor its hash.
struct TokenInfo {
  std::int64_t id = 0;
  std::string role;
  std::string label;
  std::int64_t created_ms = 0;             ///< ms since the epoch
  std::optional<std::int64_t> expires_ms;  ///< nothing: never expires
};
/// `icart-server token list`: every token, by id. Throws if there is no database at db_path.
std::vector<TokenInfo> list_tokens(const std::string& db_path);
/// `icart-server token revoke`: deletes the token; false (nothing changed) if
/// there is none with this id. A server running on the same file refuses it
/// within a second. Throws if there is no database at db_path.
bool revoke_token(const std::string& db_path, std::int64_t id);
/// `icart-server robot add`: stores a robot's secret (the agent's secret file).
void set_robot_secret(const std::string& db_path, const std::string& robot_id, const std::string& secret);

}  // namespace icart::server
