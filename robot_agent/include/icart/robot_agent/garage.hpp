#pragma once
/// @file The agent's garage work: the steps the server dispatches (approach,
/// dock, lift, transport, lower, return) carried out by the 1 kHz loop.
///
/// The server link's I/O thread turns each StepAssign into a StepPlan from a
/// preallocated pool (allocating, parsing and, for a transport, building the
/// AgentCore with the job's dock offset and role there) and submits it
/// through a lock-free queue; the loop runs it and hands back progress,
/// completion or failure through another. step() is real-time safe.
///
///  * approach, dock, return: the robot follows its own timed path (pose and
///    world velocity, linearly interpolated) with the base tracker on its
///    odometry; complete at the path's end within 5 cm / 0.05 rad. A stop
///    (cancel, lost server) slows the robot down along the path: the path
///    is followed at a reduced pace whose speed falls at the stop
///    deceleration (reached with a bounded jerk), then the step fails with
///    the cause once the robot is still.
///  * lift, lower: raise or lower the lifter and wait for the hardware to
///    report the car held (or released).
///  * transport: the paper's controller (AgentCore) with the car centre as
///    control point; the leader follows the car trajectory, the follower only
///    its forces and dx_fr. The leader completes 1 s after the trajectory's
///    end and tells the follower on the link (a done flag), which completes
///    on it. A stop fails the step with its cause. A cancel or a lost
///    server is a paced stop (AgentParams::stop_along_reference): the
///    leader's reference, the car's trajectory, slows down along the path
///    at the stop deceleration with bounded jerk while both controllers
///    keep running (the follower still only follows forces); the step
///    fails with the cause once both hold, car lifted and still. A limit or
///    a lost link stops at once (the frozen stop) and fails the step.
///  * A step with a start instant (StepAssign::start_s, on the robot's
///    clock: the sensor time) waits, holding still, until the clock reaches
///    it, so both robots of a pair start on the same tick; one received up
///    to kLateStartCatchUp after it still runs from it. A transport also
///    waits for its partner: the leader's reference starts only once it has
///    heard the follower (kPartnerWait), so a step that reached one robot
///    late delays the car instead of losing the link.
#include "icart/robot_agent/agent.hpp"
#include "icart/robot_agent/rt.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

namespace icart::robot_agent {

enum class StepKind : std::uint8_t { kApproach, kDock, kLift, kTransport, kLower, kReturn };

struct TrajPoint {
  double t = 0, x = 0, y = 0, theta = 0, vx = 0, vy = 0, omega = 0;
};

/// x_d(t) from a sampled trajectory, t measured from t0 (set when the step starts).
class TrajectoryReference final : public Reference {
 public:
  explicit TrajectoryReference(const std::vector<TrajPoint>* traj) noexcept : traj_(traj) {}
  void setStart(double t0) noexcept { t0_ = t0; }
  void at(double t, Vec3& pos, Vec3& vel) const noexcept override;

 private:
  const std::vector<TrajPoint>* traj_;
  double t0_ = 0.0;
};

/// One step, filled by the I/O thread and owned by the loop while it runs.
struct StepPlan {
  std::int64_t job_id = 0;
  std::uint32_t session = 0;          ///< the server session it came in (ServerLink::session())
  std::array<char, 64> step_id{};
  StepKind kind = StepKind::kApproach;
  Role role = Role::kLeader;
  std::vector<TrajPoint> traj;
  double start_s = -1;                ///< start on the robot's clock (< 0: at once)
  /// The car (a transport): its size [m] and mass [kg]; mass 0: not known,
  /// the controller keeps the gains it was tuned with.
  double car_length = 0, car_width = 0, car_mass_kg = 0;
  hw::net::UdpPeer partner;          ///< transport: where the partner's link listens
  std::optional<AgentCore> core;      ///< transport only
  std::unique_ptr<TrajectoryReference> ref;
};

/// What the loop reports.
struct StepEvent {
  enum Kind : std::uint8_t { kProgress, kCompleted, kFailed } kind = kProgress;
  std::int64_t job_id = 0;
  std::uint32_t session = 0;           ///< the step's StepPlan::session
  std::array<char, 64> step_id{};
  double fraction = 0.0;
  double t = 0.0;                      ///< the robot's clock (sensor time) at the event
  StopCause cause = StopCause::kNone;  ///< kFailed by a stop
  std::array<char, 96> reason{};
};

/// One transport telemetry sample for the server (api::robot::Telemetry),
/// taken every GarageExecutor::kTelemetryPeriod of the robot's clock.
struct TelemetryPoint {
  std::int64_t job_id = 0;
  std::uint32_t session = 0;       ///< the step's StepPlan::session
  std::array<char, 64> step_id{};
  Role role = Role::kLeader;
  double t = 0.0;                  ///< the robot's clock (sensor time)
  Vec3 force = Vec3::Zero();       ///< measured, at the car centre (what the controller uses)
  Vec3 estimate = Vec3::Zero();    ///< leader: its reference r; follower: its estimate x_ef
};

/// The load a transport carries: its car's mass and both lifters, and the
/// car's yaw inertia with the lifters at this robot's docked offset.
control::Load carried_load(const StepPlan& plan, const AgentParams& params);

class GarageExecutor {
 public:
  static constexpr std::size_t kPool = 4;
  /// params: controller, tracker, geometry, coupling stiffness and safety
  /// used for every job (role and dock offset come with each transport).
  GarageExecutor(const AgentParams& params, const Vec3& base_pose);
  GarageExecutor(const GarageExecutor&) = delete;
  GarageExecutor& operator=(const GarageExecutor&) = delete;

  // I/O thread.
  StepPlan* acquire() noexcept;
  /// Builds what a plan needs (the AgentCore of a transport, with params'
  /// dock offset as base_in_car and the plan's role); may throw.
  void prepare(StepPlan& plan, const AgentParams& params);
  /// Gives back a plan that will not be submitted.
  void release(StepPlan* plan) noexcept { (void)free_.push(plan); }
  void submit(StepPlan* plan) noexcept;
  bool popEvent(StepEvent& e) noexcept { return events_.pop(e); }
  /// Transport telemetry (dropped, not waited for, when nobody reads it).
  bool popTelemetry(TelemetryPoint& p) noexcept { return telemetry_.pop(p); }
  static constexpr double kTelemetryPeriod = 0.05;  ///< 20 Hz of the robot's clock
  const AgentParams& params() const noexcept { return params_; }

  // Control loop (real-time safe).
  /// One period: runs the current step (or holds still) and sends on the
  /// link if the transport asks for it.
  CommandSample step(const TickInput& in, PartnerLink& link) noexcept;
  const Vec3& odometry() const noexcept;
  /// Where the robot is, as it reports itself: its odometry with the
  /// localisation's correction that it has not applied yet (held while it
  /// carries a car as the follower, or holds one between steps).
  Vec3 pose() const noexcept;
  AgentState state() const noexcept;
  StopCause cause() const noexcept;
  bool busy() const noexcept { return active_ != nullptr; }
  /// Jerk of a path step's stop: the deceleration reaches the limit in this time [s].
  static constexpr double kStopJerkTime = 0.2;
  /// A transport's paced stop: the leader holds this many ticks, telling the
  /// follower (kLinkFlagHolding), before it gives the step up.
  static constexpr long kHoldFlagTicks = 200;
  /// A step received up to this long after its start instant still runs from it [s].
  static constexpr double kLateStartCatchUp = 0.5;
  /// A transport waits this long [s] for the partner's first datagram
  /// (AgentParams::partner_wait): the partner's step may arrive later than
  /// this robot's, more than kLateStartCatchUp late under load, and a
  /// leader that set off alone would drag the car against a follower still
  /// holding. Past that, the transport stops with the link lost.
  static constexpr double kPartnerWait = 5.0;
  /// A path step that starts from rest first turns its casters (wheels
  /// still) to its first motion when one is further off than kAlignStart,
  /// until both are within kAlignDone or for at most kAlignMaxTime; its path
  /// then starts that much later. (A robot that drove sideways from casters
  /// left 180 degrees apart by its last step, one wheel reversed, swerved
  /// into the car it was docking to.)
  static constexpr double kAlignStart = 15.0 * 3.14159265358979323846 / 180.0;
  static constexpr double kAlignDone = 3.0 * 3.14159265358979323846 / 180.0;
  static constexpr double kAlignMaxTime = 1.0;
  /// A dock completes when the robot is this close to its docked pose [m, rad].
  static constexpr double kDockSettle = 0.003;
  static constexpr double kDockSettleRad = 0.003;
  /// Once its lifter holds the car, a lift completes when the robot has
  /// given way to its coupling's force until it is below these [N, N m], or
  /// after kLiftRelaxMaxTime: the lifter takes the car at its nominal place
  /// in the car frame, so each robot's docking error (its 3 mm settle, and
  /// the odometry's drift from the truth, several mm after a long approach)
  /// loads the two couplings against each other, and the transport started
  /// from that internal force (130-140 N seen in the 3-pair run, the
  /// follower then ringing at 2.5 Hz). Giving way (the base moved along the
  /// force with time constant kLiftRelaxTau, and turned along the moment
  /// with kLiftRelaxTauYaw) unloads them before the car moves. Its casters
  /// must turn first (3 rad/s): a time constant shorter than that turn
  /// drove the base across the force while they turned, and with a car
  /// that stiction holds (a real car's, 1.2 x 0.015 of its weight) the
  /// force circled at 130-190 N instead of falling (0.1 s: 191 N to 139 N
  /// in 1.5 s; 0.3 s: to 16 N).
  static constexpr double kLiftRelaxForce = 5.0;
  static constexpr double kLiftRelaxMoment = 3.0;
  static constexpr double kLiftRelaxTau = 0.3;
  static constexpr double kLiftRelaxTauYaw = 0.5;
  static constexpr double kLiftRelaxMaxTime = 1.5;

 private:
  void begin(double t, PartnerLink& link) noexcept;
  void finish(StepEvent::Kind kind, StopCause cause, const char* reason) noexcept;
  void progress(double fraction) noexcept;
  void beginPathStop(StopCause why, double rel, double dt) noexcept;
  void pathStop(double dt, control::ControlTarget& target) noexcept;
  /// Begins the caster alignment of a path step starting now if it needs one.
  void beginAlign(const control::CasterState& encoders) noexcept;
  /// Fuses this period's odometry and fix, and applies the correction where
  /// the robot may move for it: not while it holds a car, except as the
  /// leader of a transport (its tracking of the car's path).
  void localise(const SensorSample& s) noexcept;

  AgentParams params_;
  control::CasterKinematics kin_;
  control::BaseTracker tracker_;
  control::RobotFrontEnd solo_;
  control::PoseFilter filter_;
  std::array<StepPlan, kPool> pool_;
  SpscQueue<StepPlan*, 8> free_, ready_;
  SpscQueue<StepEvent, 64> events_;
  SpscQueue<TelemetryPoint, 256> telemetry_;
  double next_telemetry_ = 0.0;
  StepPlan* active_ = nullptr;
  bool first_ = true;
  double start_t_ = 0.0, next_progress_ = 0.0, end_t_ = 0.0;
  long finishing_ticks_ = -1;
  Vec3 hold_ = Vec3::Zero();
  hw::Lift lift_ = hw::Lift::kKeep;
  AgentState state_ = AgentState::kIdle;
  StopCause cause_ = StopCause::kNone;
  bool cancel_ = false;  ///< latched for the current step
  bool started_ = false; ///< the active step has reached its start instant
  double now_ = 0.0;     ///< sensor time of the current period
  // A path step's stop (garage.cpp), paced along the path.
  bool path_stopping_ = false;
  StopCause stop_why_ = StopCause::kNone;
  StopPace pace_;
  long held_ticks_ = 0;  ///< a transport's paced stop: ticks the leader has held
  // A path step's caster alignment before it moves (kAlignStart).
  bool aligning_ = false;
  double align_until_ = 0.0;
  std::array<double, 2> align_steer_{};
  double lifted_t_ = -1.0;  ///< a lift: when its lifter took hold (kLiftRelaxForce)
};

/// The parameters a transport's controller runs with (GarageExecutor::prepare):
/// the agent's, with its gains scaled to the carried load when they follow
/// it, its impedance at its anchor, and the stops a transport makes.
AgentParams transport_params(const StepPlan& plan, const AgentParams& params);

}  // namespace icart::robot_agent
