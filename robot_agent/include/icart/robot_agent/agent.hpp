#pragma once
/// @file The agent's control core: one robot's state machine, controller
/// (the paper's leader or follower, exactly as the in-process experiment runs
/// them, through control::RobotFrontEnd), safety limits and link handling.
/// step() is the body of the 1 kHz loop and is real-time safe: noexcept, no
/// allocation, no locks. It does no I/O: the caller reads the hardware and
/// the link, calls step(), then sends what it returns.
///
/// States: running (the controller drives the base) -> stopping (a stop was
/// triggered: the base's target decelerates from its last rate at a bounded
/// rate, the car stays lifted) -> holding (target still; the car is kept
/// lifted and still). Stop causes: internal-force limit, tracking-error
/// limit, link silent for longer than the timeout, partner stopped (its
/// cause arrives on the link), server lost, cancel. Once stopped the agent
/// keeps telling its partner, so both robots decelerate together.
///
/// With AgentParams::stop_along_reference (garage transports), a cancel, a
/// lost server, or a partner that stopped for one of those is a paced stop
/// instead: the controller keeps running; the leader's reference slows down
/// along its own path (StopPace: bounded deceleration and jerk) until it is
/// still and the leader reports it at rest, then the leader holds and says
/// so on the link (kLinkFlagHolding); the follower keeps following forces
/// and holds when it hears that. A limit or a lost link during a paced stop
/// turns it into the frozen stop above (stopped_now is raised again).
#include "icart/control/controllers.hpp"
#include "icart/control/load.hpp"
#include "icart/control/quintic.hpp"
#include "icart/control/robot_frontend.hpp"
#include "icart/robot_agent/hardware.hpp"
#include "icart/robot_agent/link.hpp"

#include <array>
#include <cstdint>

namespace icart::robot_agent {


enum class Role : std::uint8_t { kLeader, kFollower };

/// Limits that stop the pair.
struct SafetyLimits {
  double max_force = 2000.0;         ///< |f| at the control point, translation [N] (internal force + friction share)
  double max_tracking_error = 0.3;   ///< |target - control point|, translation [m]
  double link_timeout = 0.2;         ///< partner silent for longer than this [s] -> stop
  double decel = 0.5;                ///< stop deceleration [m/s^2]
  double yaw_decel = 0.5;            ///< [rad/s^2]
};

struct AgentParams {
  Role role = Role::kLeader;
  /// Cancel / server-lost stops slow the reference along its path (see above).
  bool stop_along_reference = false;
  /// Paced stop: the deceleration reaches its limit in this time (bounded jerk) [s].
  double stop_jerk_time = 0.2;
  control::ControllerParams controller;  ///< dt is the control period
  /// The load `controller`'s gains were tuned for. With gains_follow_load,
  /// a garage transport whose step names its car scales them to that car's
  /// assembly (GarageExecutor::prepare, control::scale_for_load).
  control::Load tuned_load;
  bool gains_follow_load = true;
  /// A garage transport's impedance is diagonal at this robot's anchor
  /// (control::ControllerParams::anchor = base_in_car) instead of at the
  /// car centre.
  bool impedance_at_anchor = true;
  /// A garage transport's follower counts its coupling's deflection in its
  /// motion error (control::ControllerParams::count_deflection).
  bool count_deflection = true;
  double lifter_mass_kg = 30.0;           ///< each of the two lifters, part of the carried load [kg]
  control::BaseTrackerParams tracker;
  control::CasterGeometry geometry;
  Vec3 base_in_car = Vec3::Zero();        ///< this robot's docked pose in the car frame
  Vec3 coupling_stiffness{2e4, 2e4, 5e3};
  double link_rate = 50.0;                ///< dx_fr / heartbeat rate [Hz]
  /// The follower applies a dx_fr stamped at leader tick j from its tick
  /// j + latency on. In lockstep a datagram sent at tick j is always there
  /// by tick j + 1, so latency >= 1 makes runs repeat bit for bit.
  int link_latency_ticks = 1;
  /// Start handshake [s]; 0: none. A garage transport's two steps reach the
  /// robots separately, over the server's connections, and one may start
  /// later than the other. With partner_wait > 0 the core, until it first
  /// hears its partner, does not judge the link by link_timeout but waits
  /// up to partner_wait (then stops, link lost); meanwhile a leader's
  /// reference waits at its start (referenceWait()). The rig starts both
  /// robots on one tick and needs none.
  double partner_wait = 0.0;
  SafetyLimits safety;
  /// Garage: the hardware's absolute pose fixes fused with odometry
  /// (docs/agent.md, "Localisation"); a correction is spread over
  /// localisation_blend_s.
  bool use_pose_fix = true;
  control::PoseFilterParams localisation;
  double localisation_blend_s = 0.3;
};

/// The leader's reference x_d(t) and its rate.
class Reference {
 public:
  virtual ~Reference() = default;
  virtual void at(double t, Vec3& pos, Vec3& vel) const noexcept = 0;
};

/// Slowing a reference down along its own path. The pace sigma (reference
/// time per time, at most 1) scales the speeds the reference had when the
/// stop began, u0 and w0, by an envelope e(t) that falls from 1 to 0 so
/// that the linear speed falls at `decel` and the angular one at
/// `yaw_decel`, whichever takes longer (time T: both reach zero together,
/// as the path couples them); e's rate starts at the path's own tangential
/// acceleration and ramps to -1/T in `jerk_time` (bounded jerk).
/// Real-time safe.
class StopPace {
 public:
  /// Starts at reference time s.
  void begin(const Reference& ref, double s, double dt, double decel, double yaw_decel, double jerk_time) noexcept;
  /// One period: advances the reference time at the pace and gives the
  /// pose there and its rate at that pace.
  void step(const Reference& ref, double dt, Vec3& pos, Vec3& vel) noexcept;
  bool still() const noexcept { return still_; }
  double time() const noexcept { return s_; }   ///< reference time reached
  double pace() const noexcept { return sigma_; }
  double duration() const noexcept { return T_; }

 private:
  double s_ = 0, u0_ = 0, w0_ = 0, e_ = 0, ed_ = 0, T_ = 1, jerk_time_ = 0.2, sigma_ = 1;
  bool still_ = false;
};

/// The paper's quintic move as a Reference.
class QuinticReference final : public Reference {
 public:
  explicit QuinticReference(const control::QuinticMove& m) : move_(m) {}
  void at(double t, Vec3& pos, Vec3& vel) const noexcept override {
    const auto s = move_.at(t);
    pos = s.pos;
    vel = s.vel;
  }

 private:
  control::QuinticMove move_;
};

/// What one period brings in.
struct TickInput {
  SensorSample sensor;
  std::array<LinkMessage, 8> link{};  ///< datagrams received since the last period
  int n_link = 0;
  bool cancel = false;
  bool server_lost = false;
  /// Garage mode: the server link's current session (ServerLink::session()).
  /// A step that came in an older one is stopped as if the server were lost.
  std::uint32_t server_session = 0;
};

/// What one period sends out.
struct TickOutput {
  CommandSample command;
  bool send_link = false;
  LinkMessage link;
  bool stopped_now = false;  ///< a stop was triggered in this period
  Vec3 wrench = Vec3::Zero();  ///< the measured force the controller used (at the control point)
};

class AgentCore {
 public:
  /// Throws std::invalid_argument on invalid parameters, or if a leader has
  /// no reference. `reference` must outlive the core (leader only).
  AgentCore(const AgentParams& params, const Vec3& base_pose, const Reference* reference);
  AgentCore(const AgentCore&) = delete;
  AgentCore& operator=(const AgentCore&) = delete;

  /// One control period. Real-time safe.
  TickOutput step(const TickInput& in) noexcept;

  /// Starts over at rest at a base pose (a new transport). Real-time safe.
  void restart(const Vec3& base_pose) noexcept;
  /// Flags sent with every link datagram from now on (kLinkFlagDone). Once
  /// kLinkFlagDone is set the partner's silence is no stop: the follower
  /// completes its transport on that flag and stops sending.
  void setLinkFlags(std::uint8_t f) noexcept { link_flags_ = f; }
  /// Flags of the newest datagram from the partner.
  std::uint8_t peerFlags() const noexcept { return peer_flags_; }

  AgentState state() const noexcept { return state_; }
  /// The current stop is a paced one (see stop_along_reference).
  bool pacedStop() const noexcept { return paced_; }
  StopCause cause() const noexcept { return cause_; }
  StopCause peerCause() const noexcept { return peer_cause_; }
  std::uint64_t stopTick() const noexcept { return stop_tick_; }
  const Vec3& heldDxFr() const noexcept { return held_; }
  const control::LeaderController::State& leaderState() const noexcept { return ls_; }
  const control::FollowerController::State& followerState() const noexcept { return fs_; }
  const control::RobotFrontEnd& frontEnd() const noexcept { return io_; }
  /// Moves its odometry by a localisation's correction. Real-time safe.
  void correctPose(const control::PoseCorrection& c) noexcept { io_.correct(c); }
  const AgentParams& params() const noexcept { return p_; }
  /// How long the leader's reference has waited for the partner's first
  /// datagram (AgentParams::partner_wait): the reference runs that much late.
  double referenceWait() const noexcept { return ref_wait_; }
  /// Whether the partner has been heard since the start (restart()).
  bool partnerHeard() const noexcept { return have_seq_; }

 private:
  void trigger(StopCause c, std::uint64_t tick, const control::ControlTarget& from, double t) noexcept;
  /// A paced stop turned into the frozen one.
  void harden(StopCause c, std::uint64_t tick) noexcept;
  void intake(const TickInput& in, std::uint64_t k) noexcept;

  AgentParams p_;
  control::LeaderController leader_;
  control::FollowerController follower_;
  control::CasterKinematics kin_;
  control::BaseTracker tracker_;
  control::RobotFrontEnd io_;
  const Reference* ref_;
  control::LeaderController::State ls_;
  control::FollowerController::State fs_;
  long link_period_;
  long timeout_ticks_;
  long wait_ticks_;  ///< partner_wait in ticks (0: no handshake)

  AgentState state_ = AgentState::kRunning;
  StopCause cause_ = StopCause::kNone;
  StopCause peer_cause_ = StopCause::kNone;
  bool paced_ = false;
  StopPace pace_;
  std::uint64_t stop_tick_ = 0;
  control::ControlTarget stop_target_;
  control::ControlTarget last_target_;
  bool first_ = true;
  std::uint64_t last_rx_tick_ = 0;  ///< the start's tick until the partner is first heard
  double ref_wait_ = 0.0;  ///< the leader's reference waited this long for the partner [s]
  bool have_seq_ = false;  ///< the partner has been heard since the start
  std::uint32_t last_seq_ = 0;
  std::uint32_t seq_ = 0;
  Vec3 held_ = Vec3::Zero();
  bool held_rest_ = true;  ///< the leader's reference-at-rest bit, held with dx_fr
  std::uint8_t link_flags_ = 0, peer_flags_ = 0;
  std::array<LinkMessage, 16> pending_{};
  std::size_t pending_head_ = 0, pending_n_ = 0;
};

}  // namespace icart::robot_agent
