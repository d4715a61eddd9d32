#pragma once
// The robot protocol: messages between the server's robot gateway and each
// robot agent, over TCP, each message one frame (see framing.hpp) whose
// payload is a JSON object with a "type" field.
//
// Session:
//   agent  -> Hello{robot_id, link_address}
//   server -> Challenge{nonce}                       (32 random bytes, hex)
//   agent  -> AuthResponse{mac}  mac = hex(HMAC-SHA256(secret,
//                                 "icart-robot-auth-v1|" + robot_id + "|" + nonce))
//   server -> AuthResult{ok, reason, heartbeat_interval_ms, heartbeat_timeout_ms}
//   then, both ways at any time:
//   agent  -> Heartbeat, StateReport, StepProgress, StepCompleted, StepFailed,
//             Stopped, Telemetry
//   server -> RoleAssign, StepAssign, Stop, HeartbeatAck
// The secret never crosses the wire. A robot that sends nothing for
// heartbeat_timeout_ms is declared dead by the server and disconnected.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "icart/api/messages.hpp"

namespace icart::api::robot {

/// Version of the message set; carried in every frame header and in Hello.
inline constexpr int kProtocolVersion = 1;

/// One trajectory sample: time from the step's start (s), pose (m, rad) and
/// world-frame velocity (m/s, rad/s). On the wire: [t, x, y, theta, vx, vy,
/// omega]; a 4-element [t, x, y, theta] is accepted with zero velocity.
struct Sample {
  double t = 0;
  double x = 0, y = 0, theta = 0;
  double vx = 0, vy = 0, omega = 0;
};

enum class Role { leader, follower };
std::string_view to_string(Role r);

/// The steps the server dispatches; each maps to one job state.
enum class StepKind { approach, dock, lift, transport, lower, ret };
std::string_view to_string(StepKind k);   // ret -> "return"
std::optional<StepKind> step_kind_from(std::string_view s);

/// What the robot is doing, as it reports it.
enum class RobotMode { idle, busy, stopped, fault };
std::string_view to_string(RobotMode m);

struct Hello {
  std::string robot_id;
  int protocol_version = kProtocolVersion;
  std::string link_address;   ///< host:port where this agent accepts the partner link
};
struct Challenge {
  std::string nonce;          ///< hex
};
struct AuthResponse {
  std::string mac;            ///< hex HMAC-SHA256 (see challenge_mac)
};
struct AuthResult {
  bool ok = false;
  std::string reason;
  int heartbeat_interval_ms = 500;
  int heartbeat_timeout_ms = 2000;
};
/// clock_s (optional, < 0 = absent): the robot's time on the garage's shared
/// clock, e.g. simulated time; used when the server runs with
/// --plan-clock robots.
struct Heartbeat {
  std::int64_t seq = 0;
  double clock_s = -1;
};
struct HeartbeatAck {
  std::int64_t seq = 0;
};
/// Pose and state report; sent at a few Hz and after every mode change.
struct StateReport {
  Pose2 pose;
  RobotMode mode = RobotMode::idle;
  bool lifted = false;
  std::int64_t job_id = 0;
  std::string step_id;
  double clock_s = -1;          ///< as in Heartbeat
};
/// Sets the robot's role for a job before its first step.
struct RoleAssign {
  std::int64_t job_id = 0;
  Role role = Role::leader;
  std::string partner_id;
  std::string partner_link_address;   ///< partner's Hello.link_address
};
/// One step of a job for this robot. approach, dock and return carry the
/// robot's own trajectory; transport carries the carried assembly's
/// trajectory for the leader and none for the follower (it follows by force);
/// lift and lower carry none. Sample times are relative to the step's start,
/// one instant common to both robots of the pair: a sample at t > 0 at the
/// head of a trajectory is a planned wait (the robot stands still until then).
/// start_s (optional, < 0 = absent): that instant on the garage's shared clock
/// (the clock_s the robots report; sent with --plan-clock robots). The robot
/// holds until its clock reaches start_s and then starts the step; without it
/// the step starts when it is received (the server sends it at its start).
struct StepAssign {
  std::int64_t job_id = 0;
  std::string step_id;                ///< unique, e.g. "12:transport"
  StepKind kind = StepKind::approach;
  Role role = Role::leader;
  std::vector<Sample> trajectory;
  /// The robot's docked pose in the car's frame (x forward along the car,
  /// y to the left): with the car trajectory it gives the robot's own path.
  Pose2 dock_offset;
  double start_s = -1;
  /// The car the step concerns (optional: mass_kg 0 = not sent), with its
  /// mass: the robots set their controller's gains from it (a transport).
  /// The follower still never receives the car's trajectory.
  CarDims car;
};
struct StepProgress {
  std::int64_t job_id = 0;
  std::string step_id;
  double fraction = 0;                ///< 0..1 of this step
};
struct StepCompleted {
  std::int64_t job_id = 0;
  std::string step_id;
  double clock_s = -1;                ///< when it completed, as in Heartbeat (optional)
};
struct StepFailed {
  std::int64_t job_id = 0;
  std::string step_id;
  std::string reason;
};
/// Server -> robot: stop now (controlled deceleration, car kept lifted).
struct Stop {
  std::int64_t job_id = 0;
  std::string cause;                  ///< cancel, partner_lost, server_shutdown, ...
};
/// Robot -> server: the robot stopped on its own (limit, lost link, ...).
struct Stopped {
  std::int64_t job_id = 0;
  std::string cause;
};

/// One telemetry sample of a transport. clock_s: the robot's time on the
/// garage's shared clock (as in Heartbeat). fx, fy (N), mz (N m): the
/// measured force at the car centre, world frame, as the controller uses it.
/// x, y, theta (m, rad), world frame at the car centre: the leader's
/// reference r (x_d, or x_d - c in improved mode), the follower's estimate
/// x_ef of it. The estimation error is the follower's x_ef minus the
/// leader's r at the same clock_s (docs/control.md).
struct TelemetrySample {
  double clock_s = 0;
  double fx = 0, fy = 0, mz = 0;
  double x = 0, y = 0, theta = 0;
};
/// Robot -> server, during a transport, a few times per second: the samples
/// (10-20 Hz of the robot's clock) since the last message. On the wire each
/// sample is [clock_s, fx, fy, mz, x, y, theta].
struct Telemetry {
  std::int64_t job_id = 0;
  std::string step_id;
  Role role = Role::leader;
  std::vector<TelemetrySample> samples;  ///< at most kMaxTelemetrySamples, clock_s not decreasing
};
inline constexpr std::size_t kMaxTelemetrySamples = 1000;

using Message = std::variant<Hello, Challenge, AuthResponse, AuthResult, Heartbeat,
                             HeartbeatAck, StateReport, RoleAssign, StepAssign,
                             StepProgress, StepCompleted, StepFailed, Stop, Stopped,
                             Telemetry>;

/// The "type" string of a message ("hello", "step_assign", ...).
std::string_view type_name(const Message& m);
/// JSON payload of one frame.
std::string encode(const Message& m);
/// Parses and validates one frame payload; never throws.
Parsed<Message> decode(std::string_view payload);

/// A robot id: 1-64 of A-Z a-z 0-9 . _ - (it appears in logs, labels and
/// file names, so nothing that could break a line or a path).
bool valid_robot_id(std::string_view id) noexcept;

/// The challenge-response MAC (hex) an agent sends for a nonce.
std::string challenge_mac(std::string_view secret, std::string_view robot_id,
                          std::string_view nonce_hex);

}  // namespace icart::api::robot
