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
/// two atomic flags (cancel requested, server lost), so the loop stays
/// real-time safe while this thread allocates, parses JSON and blocks.
#include "icart/robot_agent/rt.hpp"
#include "icart/sim/hw_protocol.hpp"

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
};

/// A snapshot the control loop publishes.
struct PublishedState {
  std::uint64_t tick = 0;
  double t = 0;                    ///< the robot's clock (sensor time), reported as clock_s
  double x = 0, y = 0, theta = 0;  ///< odometry
  sim::hw::AgentState state = sim::hw::AgentState::kIdle;
  sim::hw::StopCause cause = sim::hw::StopCause::kNone;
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

  /// What happened, for the agent's report (not real-time).
  std::string stopCauseFromServer() const;
  int heartbeatIntervalMs() const noexcept { return hb_interval_ms_; }
  int heartbeatTimeoutMs() const noexcept { return hb_timeout_ms_; }

 private:
  void run() noexcept;

  struct Impl;
  std::unique_ptr<Impl> impl_;
  ServerLinkOptions opt_;
  SpscQueue<PublishedState, 64> states_;
  std::atomic<bool> cancel_{false}, cancel_pending_{false}, lost_{false}, quit_{false};
  GarageExecutor* executor_ = nullptr;
  int hb_interval_ms_ = 500, hb_timeout_ms_ = 2000;
};

}  // namespace icart::robot_agent
