// icart-server: the garage server.
//   icart-server --garage FILE --db PATH [--http P] [--tcp P] [--robots P]
//   icart-server token create --role ROLE --db PATH [--label L] [--expires-in SECONDS]
//   icart-server token list --db PATH
//   icart-server token revoke ID --db PATH
//   icart-server robot add --id R1 --db PATH --secret-file F
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>

#include "icart/api/crypto.hpp"
#include "icart/api/robot_protocol.hpp"
#include "icart/server/server.hpp"

namespace {

/// A new secret file, readable by its owner only (created with mode 0600,
/// never an existing file rewritten).
void write_secret_file(const std::string& path, const std::string& secret) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) throw std::runtime_error("cannot create " + path + ": " + std::strerror(errno));
  const std::string line = secret + "\n";
  const bool ok = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size());
  if (::close(fd) != 0 || !ok) throw std::runtime_error("cannot write " + path);
}

/// ms since the epoch as UTC, ISO 8601 to the second.
std::string utc_time(std::int64_t ms) {
  const std::time_t t = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

/// A label as typed, but no control character reaches the terminal.
std::string printable(std::string s) {
  for (char& c : s) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  }
  return s;
}

std::string expiry_text(const std::optional<std::int64_t>& expires_ms) {
  if (!expires_ms) return "never";
  const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  return utc_time(*expires_ms) + (*expires_ms <= now_ms ? " (expired)" : "");
}

/// `token list`: one line per token, never its secret or hash.
void print_tokens(const std::vector<icart::server::TokenInfo>& tokens) {
  std::printf("%-6s %-8s %-20s %-30s %s\n", "id", "role", "created", "expires", "label");
  for (const auto& t : tokens) {
    std::printf("%-6lld %-8s %-20s %-30s %s\n", static_cast<long long>(t.id), t.role.c_str(),
                utc_time(t.created_ms).c_str(), expiry_text(t.expires_ms).c_str(), printable(t.label).c_str());
  }
}

}  // namespace

int main(int argc, char** argv) {
  using namespace icart;
  CLI::App app{"iCART garage server: REST and TCP job API, robot gateway, SQLite state"};
  server::ServerOptions o;
  int read_timeout_ms = 30000, header_timeout_ms = 10000, handshake_timeout_ms = 5000;
  int hb_interval = 500, hb_timeout = 2000, park_wait_s = 120;
  std::string log_level = "info";
  app.add_option("--garage", o.garage_file, "garage file (icart-garage/1 JSON)");
  app.add_option("--db", o.db_path, "SQLite database (created and migrated if needed)");
  app.add_option("--bind", o.bind, "address to listen on")->capture_default_str();
  app.add_option("--http", o.http_port, "REST port (0 = any free port)")->capture_default_str();
  app.add_option("--tcp", o.tcp_port, "plain TCP NDJSON job port (0 = any)")->capture_default_str();
  app.add_option("--robots", o.robots_port, "robot gateway port (0 = any)")->capture_default_str();
  app.add_option("--threads", o.threads, "network I/O threads")->capture_default_str();
  app.add_option("--max-connections", o.max_connections, "per listener, the reserve included")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-connections-per-address", o.max_connections_per_address,
                 "per listener and client address")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--reserved-connections", o.reserved_connections,
                 "the HTTP listener's last slots: while they are in use only /healthz and requests with a valid "
                 "token are served")
      ->capture_default_str();
  app.add_option("--max-sse-streams", o.max_sse_streams, "event streams in all")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-sse-per-token", o.max_sse_per_token, "event streams of one token")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--body-limit", o.body_limit, "max request body / line bytes")->capture_default_str();
  app.add_option("--header-timeout-ms", header_timeout_ms,
                 "an HTTP request's headers must arrive within this of the connection's start or the previous "
                 "response")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--handshake-timeout-ms", handshake_timeout_ms,
                 "a robot must authenticate within this of connecting")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--read-timeout-ms", read_timeout_ms, "an HTTP body after its headers, a TCP line")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--heartbeat-interval-ms", hb_interval, "robot heartbeat period")->capture_default_str();
  app.add_option("--heartbeat-timeout-ms", hb_timeout, "silence after which a robot is dead")
      ->capture_default_str();
  app.add_option("--plan-time-limit", o.plan_time_limit_s, "s per job")->capture_default_str();
  app.add_option("--park-max-wait-s", park_wait_s, "a park older than this goes before retrieves")
      ->capture_default_str();
  std::int64_t replan_backoff_ms = 1000;
  double replan_max_wait_s = 600;
  app.add_option("--replan-backoff-ms", replan_backoff_ms,
                 "a plan blocked by other jobs: wait this long before planning again (doubled each time, "
                 "at most 30 s; another job's end cuts it short)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--replan-max-tries", o.replan_max_tries, "blocked plans before the job fails")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--replan-max-wait-s", replan_max_wait_s, "s after its first blocked plan before the job fails")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  bool dispatch_early = false;
  app.add_flag("--dispatch-early", dispatch_early,
               "send each step when the previous one completes instead of at its planned time "
               "(single pair or test robots; other pairs' reservations assume planned times)");
  std::string plan_clock = "wall";
  app.add_option("--plan-clock", plan_clock,
                 "wall: the server's clock; robots: the largest clock_s robots report (simulated "
                 "time in lockstep), so steps go out at their planned simulated time")
      ->check(CLI::IsMember({"wall", "robots"}))
      ->capture_default_str();
  server::PlannerAdapterOptions po;
  app.add_option("--lift-s", po.lift_s,
                 "s each plan keeps from both robots docked to the transport (lift and hand-overs)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--lower-s", po.lower_s,
                 "s each plan keeps from the transport's end to the returns (its completion, lower, hand-overs)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  bool no_web = false;
  app.add_option("--web-root", o.web_root,
                 "the dashboard's folder, served at / (default: <bin>/../share/icart/dashboard)");
  app.add_flag("--no-web", no_web, "serve no dashboard");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")->capture_default_str();

  auto* token = app.add_subcommand("token", "manage API tokens");
  auto* create = token->add_subcommand("create", "create a token and print it");
  std::string role, label, tdb;
  create->add_option("--role", role, "viewer, operator or admin")->required();
  create->add_option("--db", tdb, "database")->required();
  create->add_option("--label", label, "who the token is for");
  std::int64_t expires_in = 0;
  auto* expires_opt = create->add_option("--expires-in", expires_in,
                                         "seconds from now until the token is refused (1 to 315360000, "
                                         "10 years; default: it never expires)");
  auto* list = token->add_subcommand("list", "list tokens: id, role, created, expires, label (never the secret)");
  list->add_option("--db", tdb, "database")->required();
  auto* revoke = token->add_subcommand("revoke", "revoke a token: a running server refuses it within 1 s");
  std::int64_t revoke_id = 0;
  revoke->add_option("id", revoke_id, "the token's id (token list)")->required();
  revoke->add_option("--db", tdb, "database")->required();
  token->require_subcommand(1);

  auto* robot = app.add_subcommand("robot", "manage robot credentials");
  auto* add = robot->add_subcommand("add", "store a robot's secret (creating the file if missing)");
  std::string rid, rdb, secret_file;
  add->add_option("--id", rid, "robot id")->required();
  add->add_option("--db", rdb, "database")->required();
  add->add_option("--secret-file", secret_file, "the agent's secret file")->required();
  robot->require_subcommand(1);

  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));
  try {
    if (create->parsed()) {
      std::optional<std::int64_t> lifetime;
      if (expires_opt->count() > 0) lifetime = expires_in;
      std::cout << server::create_token(tdb, role, label, lifetime) << std::endl;
      return 0;
    }
    if (list->parsed()) {
      print_tokens(server::list_tokens(tdb));
      return 0;
    }
    if (revoke->parsed()) {
      if (!server::revoke_token(tdb, revoke_id)) throw std::runtime_error("no token with id " + std::to_string(revoke_id));
      std::cout << "token " << revoke_id << " revoked" << std::endl;
      return 0;
    }
    if (add->parsed()) {
      if (!api::robot::valid_robot_id(rid))
        throw std::runtime_error("robot id must be 1-64 of the characters A-Z a-z 0-9 . _ -");
      std::string secret;
      std::ifstream in(secret_file);
      if (in) {
        std::getline(in, secret);
      } else {
        secret = api::random_hex(32);
        write_secret_file(secret_file, secret);
      }
      server::set_robot_secret(rdb, rid, secret);
      std::cout << "robot " << rid << " secret stored (file " << secret_file << ")" << std::endl;
      return 0;
    }
    if (o.garage_file.empty() || o.db_path.empty()) {
      std::cerr << "icart-server: --garage and --db are required\n" << app.help();
      return 2;
    }
    o.read_timeout = std::chrono::milliseconds(read_timeout_ms);
    o.header_timeout = std::chrono::milliseconds(header_timeout_ms);
    o.handshake_timeout = std::chrono::milliseconds(handshake_timeout_ms);
    o.heartbeat_interval = std::chrono::milliseconds(hb_interval);
    o.heartbeat_timeout = std::chrono::milliseconds(hb_timeout);
    o.park_max_wait = std::chrono::milliseconds(park_wait_s * 1000);
    o.dispatch_at_plan_time = !dispatch_early;
    o.replan_backoff = std::chrono::milliseconds(replan_backoff_ms);
    o.replan_max_wait = std::chrono::milliseconds(static_cast<std::int64_t>(replan_max_wait_s * 1000));
    o.robot_clock = plan_clock == "robots";
    if (no_web) o.web_root.clear();
    else if (o.web_root.empty()) o.web_root = server::default_web_root();
    server::Server srv(o, [po](const layout::Layout& l) { return server::make_planner_adapter(l, po); });
    const auto p = srv.start();
    std::cout << "icart-server listening http=" << p.http << " tcp=" << p.tcp << " robots=" << p.robots
              << std::endl;
    srv.run();
    std::cout << "icart-server stopped" << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-server: " << e.what() << std::endl;
    return 1;
  }
}
