#pragma once
/// @file The garage simulator process's engine: a GarageWorld served to one
/// agent per robot over the hardware protocol (hw_protocol.hpp), in lockstep
/// (the world advances one tick when every connected agent has answered; no
/// agent, no wait) or in real time. Agents name their robot in Hello
/// (robot_id = the layout's robot id) and may connect at any time; a robot
/// whose agent is gone stops its wheels and keeps its lifter as it was.
#include "icart/sim/garage_world.hpp"
#include "icart/hw/protocol.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace icart::sim {

struct GarageServerOptions {
  GarageWorldOptions world;
  double dt = 1e-3;
  std::uint64_t ticks = 0;  ///< 0: run until stopped (requestStop) or every agent has left
  hw::ClockMode mode = hw::ClockMode::kLockstep;
  int wait_agents = 0;      ///< agents to wait for before the first tick
  std::string host = "127.0.0.1";
  int port = 0;
  int connect_timeout_ms = 20000;
  int agent_timeout_ms = 5000;
  double status_every_s = 0.0;  ///< simulated seconds between status lines (0: none)
  int control_port = 0;          ///< control channel (NDJSON) on host:control_port; 0: any free port
};

class GarageServer {
 public:
  explicit GarageServer(const GarageServerOptions& options);
  ~GarageServer();
  GarageServer(const GarageServer&) = delete;
  GarageServer& operator=(const GarageServer&) = delete;

  int port() const noexcept;
  /// The control channel: one JSON object per line each way, answered
  /// between ticks:
  ///   {"cmd":"place_car","id":"C7","at":"IN1"|"SLOT"|"x,y,heading_deg","length_m":4.5,"width_m":1.8,
///    "mass_kg":1500 (optional: assumed from the size)}
  ///   {"cmd":"remove_car","id":"C7"}        {"cmd":"status"}
  /// -> {"ok":true,...} or {"ok":false,"error":"..."}; lines over 4 KiB close the connection.
  int controlPort() const noexcept;
  /// Runs; `line` receives JSON status lines and, at the end, the report
  /// (robots, cars and contacts). Throws std::runtime_error if the awaited
  /// agents do not connect in time.
  void run(const std::function<void(const std::string&)>& line);
  /// Asks run() to finish after the current tick (thread- and signal-safe).
  void requestStop() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace icart::sim
