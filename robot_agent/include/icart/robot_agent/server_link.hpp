#pragma once
/// @file The agent's connection to the server's robot gateway (protocol in
/// api/include/icart/api/robot_protocol.hpp): Hello, the challenge-response
/// (HMAC-SHA256 of the robot's secret; the secret never crosses the wire),
/// then heartbeats at the server's interval, state reports at 5 Hz and every
/// 0.5 s of the robot's clock (so a server on --plan-clock robots follows
/// simulated time closely however fast it runs), both carrying clock_s,
/// Stopped when the robot stops on its own, and Stop from the server.
///
/// It runs on its own I/O thread. The control loop talks to it only through
/// lock-free structures: it publishes its state into an SPSC queue and reads
/// atomics (cancel requested, server lost, session number), so the loop
/// stays real-time safe while this thread allocates, parses JSON and blocks.
///
/// Reconnection: when the connection breaks or the server goes silent the
/// link reports the server lost (the loop stops the robot and holds) and
/// tries again with exponential back-off (backoff_initial_ms, doubling, at
/// most backoff_max_ms, with +-20 % jitter so that a garage's agents do not
/// all knock at once): a new Hello, the challenge-response, then a state
/// report at once with the robot's pose, state and lifter, so a restarted
/// server can re-plan from where the robot is. Each authenticated
/// connection is a session with its own number (session()); steps carry the
/// session they came in, and events or telemetry of an older session's
/// steps are dropped rather than told to the new server (a restarted
/// server re-plans those jobs; an old step's late "failed" could otherwise
/// end the re-planned job). A refused authentication at a reconnect is
/// retried at backoff_max_ms (an operator may fix the secret); the first
/// connect() still throws.
#include "icart/robot_agent/rt.hpp"
#include "icart/robot_agent/state.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

namespace icart::robot_agent {

class GarageExecutor;

struct ServerLinkOptions {
  std::string host = "127.0.0.1";
  int port = 0;
  std::string robot_id;
  std::string secret;        ///< the robot's shared secret (from --secret-file)
  std::string link_address;  ///< host:port of this agent's partner link, told to the server
  int connect_timeout_ms = 10000;
  bool reconnect = true;          ///< try again after the server is lost
  int backoff_initial_ms = 100;   ///< first wait before a reconnect attempt
  int backoff_max_ms = 2000;      ///< longest wait between attempts
};

/// A snapshot the control loop publishes.
struct PublishedState {
  std::uint64_t tick = 0;
  double t = 0;                    ///< the robot's clock (sensor time), reported as clock_s
  double x = 0, y = 0, theta = 0;  ///< odometry
  AgentState state = AgentState::kIdle;
  StopCause cause = StopCause::kNone;
  bool lifted = false;
  bool busy = false;  ///< running a step
};

class ServerLink {
 public:
  explicit ServerLink(ServerLinkOptions options);
  ~ServerLink();
  ServerLink(const ServerLink&) = delete;
  ServerLink& operator=(const ServerLink&) = delete;

  /// Connects and authenticates (blocking). Throws std::runtime_error with
  /// the server's reason if it refuses.
  void connect();
  /// Garage mode: the executor that runs the steps the server assigns (it
  /// must outlive the link). Without one, steps are refused with StepFailed.
  void setExecutor(GarageExecutor* executor) noexcept { executor_ = executor; }
  /// Starts the I/O thread (after connect()).
  void start();
  /// Stops the I/O thread and closes the connection.
  void shutdown() noexcept;

  /// Control loop side (real-time safe).
  void publish(const PublishedState& s) noexcept { (void)states_.push(s); }
  bool cancelRequested() const noexcept { return cancel_.load(std::memory_order_acquire); }
  /// Garage mode: true once per server Stop (the current step is cancelled, later jobs are not).
  bool takeCancel() noexcept { return cancel_pending_.exchange(false, std::memory_order_acq_rel); }
  bool serverLost() const noexcept { return lost_.load(std::memory_order_acquire); }
  /// Number of the current (or last) authenticated session: 1 after
  /// connect(), one more at each reconnect. Steps carry it (StepPlan::session).
  std::uint32_t session() const noexcept { return session_.load(std::memory_order_acquire); }
  /// How many times the server was lost so far.
  std::uint32_t lostCount() const noexcept { return lost_count_.load(std::memory_order_acquire); }

  /// What happened, for the agent's report (not real-time).
  std::string stopCauseFromServer() const;
  int heartbeatIntervalMs() const noexcept { return hb_interval_ms_.load(std::memory_order_relaxed); }
  int heartbeatTimeoutMs() const noexcept { return hb_timeout_ms_.load(std::memory_order_relaxed); }

 private:
  void run() noexcept;
  void handshake(int connect_timeout_ms);
  void serve();
  void idleBetweenSessions();
  bool reconnect();

  struct Impl;
  std::unique_ptr<Impl> impl_;
  ServerLinkOptions opt_;
  SpscQueue<PublishedState, 64> states_;
  std::atomic<bool> cancel_{false}, cancel_pending_{false}, lost_{false}, quit_{false};
  std::atomic<std::uint32_t> session_{0}, lost_count_{0};
  GarageExecutor* executor_ = nullptr;
  std::atomic<int> hb_interval_ms_{500}, hb_timeout_ms_{2000};  // set at each authentication
};

}  // namespace icart::robot_agent
