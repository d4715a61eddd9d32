#pragma once
/// @file The simulator process for the paper's two-robot rig: it serves each
/// robot's hardware (casters, encoders, force sensor) to one agent over TCP
/// with the hardware protocol (hw_protocol.hpp), in lockstep or real time,
/// records every tick, and watches for contacts.
#include "icart/hw/protocol.hpp"
#include "icart/sim/rig.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace icart::sim {

/// One tick of the rig's record (fixed-size; the log file is a header then
/// these records, little-endian). Truth first, then what each agent reported
/// in its command for this tick.
struct RigLogRecord {
  std::uint64_t tick = 0;
  double t = 0.0;
  std::array<double, 3> car{};                    ///< true car-centre pose
  std::array<std::array<double, 3>, 2> base{};    ///< true base poses
  std::array<std::array<double, 3>, 2> wrench{};  ///< true coupling wrench on each robot, world frame, at the car centre
  std::array<std::array<double, 3>, 2> estimate{};
  std::array<std::array<double, 3>, 2> aux{};
  std::array<std::array<double, 3>, 2> dx_fr{};
  std::array<std::uint8_t, 2> state{};
  std::array<std::uint8_t, 2> cause{};
  std::array<std::uint8_t, 2> alive{};  ///< 1 while the robot's agent is connected
  std::array<std::uint8_t, 2> pad{};
};

/// Reads a log written by RigServer; throws std::runtime_error if the file
/// is missing or not a rig log of this version.
std::vector<RigLogRecord> readRigLog(const std::string& path);

/// Options of the rig simulator.
struct RigServerOptions {
  RigParams rig;
  Vec3 car_pose = Vec3::Zero();
  double dt = 1e-3;
  std::uint64_t ticks = 30001;  ///< ticks to run (0: until every agent has gone)
  hw::ClockMode mode = hw::ClockMode::kLockstep;
  int agents = 2;               ///< agents to wait for before the first tick
  std::string host = "127.0.0.1";
  int port = 0;
  std::string log_path;         ///< empty: no log
  int connect_timeout_ms = 20000;
  /// Lockstep: an agent that sends no command for this long (wall clock) is
  /// declared lost, and its robot is stopped. A process killed is seen at once.
  int agent_timeout_ms = 5000;
  /// Lockstep: poll (yielding) this long for a command before blocking.
  int spin_us = 0;
  /// Contact monitor: coupling travel before the base strikes the car.
  double coupling_travel_m = 0.05;
  double coupling_travel_rad = 0.1;
  Vec2 robot_size{2.3, 1.0};  ///< footprint of a base (length along its x, width)
};

/// A contact the monitor saw (edge-triggered: one per episode).
struct Contact {
  std::uint64_t tick = 0;
  std::string what;
};

/// What happened to one robot.
struct RobotReport {
  std::string id;
  bool connected = false;
  std::int64_t lost_tick = -1;  ///< its agent disconnected or timed out
  std::uint8_t stop_cause = 0;  ///< first stop cause it reported (the agent's stop cause code)
  std::int64_t stop_tick = -1;
  std::int64_t still_tick = -1;  ///< first tick at which it reported holding after a stop
};

struct RigReport {
  std::uint64_t ticks = 0;
  Vec3 final_car = Vec3::Zero();
  std::array<Vec3, 2> final_base{Vec3::Zero(), Vec3::Zero()};
  std::array<RobotReport, 2> robots;
  std::vector<Contact> contacts;
  double wall_s = 0.0;
  double rt_period_p50_us = 0.0, rt_period_p99_us = 0.0, rt_period_max_us = 0.0;  ///< real-time mode only
};

/// The report as one JSON object.
std::string reportJson(const RigReport& r);

class RigServer {
 public:
  /// Binds the listening socket (port() tells which). Throws on bad options.
  explicit RigServer(const RigServerOptions& options);
  ~RigServer();
  RigServer(const RigServer&) = delete;
  RigServer& operator=(const RigServer&) = delete;

  int port() const noexcept;
  /// Waits for the agents, runs the ticks, ends the session. Throws
  /// std::runtime_error if the agents do not connect in time.
  RigReport run();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace icart::sim
