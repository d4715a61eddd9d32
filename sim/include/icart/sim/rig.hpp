#pragma once
/// @file The simulated rig: the carried assembly (car + two lifters) as a
/// planar rigid body with rolling friction, robot bases driven through their
/// casters, and a stiff 3-DOF spring-damper between each base and its lifter
/// whose deflection is what that robot's force sensor reads.
///
/// These are the building blocks of the garage simulator as well as of the
/// in-process experiment. Everything is deterministic for a given seed, and
/// step() allocates nothing.
#include "icart/control/caster.hpp"
#include "icart/control/types.hpp"

#include <array>
#include <cstdint>
#include <random>

namespace icart::sim {

using control::Vec2;
using control::Vec3;

/// Actuator limits of a caster.
struct CasterLimits {
  double max_steer_rate = 3.0;    ///< [rad/s]; infinity = the paper's instant steering
  double max_wheel_accel = 10.0;  ///< [rad/s^2]
  double max_wheel_rate = 15.0;   ///< [rad/s]
};

/// A robot base: its casters follow their commands under the limits, and the
/// base moves with the least-squares rigid motion of the caster contact
/// velocities (the wheels are stiff and the motors strong: the base is a
/// velocity source, unaffected by the coupling force).
class SimBase {
 public:
  SimBase(const control::CasterGeometry& geometry, const CasterLimits& limits, const Vec3& pose,
          double initial_steer);

  /// Sets the caster targets (held until the next command).
  void command(const control::CasterState& target) noexcept { target_ = target; }
  /// Stops the wheels (decelerating under the limit), keeping the steering.
  void stop() noexcept;
  /// Advances the casters and the pose by dt.
  void step(double dt) noexcept;

  const Vec3& pose() const noexcept { return pose_; }
  /// World-frame twist (vx, vy, omega).
  const Vec3& worldTwist() const noexcept { return world_twist_; }
  /// True caster steering angles and wheel rates.
  const control::CasterState& casters() const noexcept { return actual_; }
  const control::CasterKinematics& kinematics() const noexcept { return kin_; }
  void setPose(const Vec3& p) noexcept { pose_ = p; }

 private:
  control::CasterKinematics kin_;
  CasterLimits limits_;
  Vec3 pose_;
  Vec3 body_twist_ = Vec3::Zero();
  Vec3 world_twist_ = Vec3::Zero();
  control::CasterState actual_;
  control::CasterState target_;
};

/// Mass and friction of the carried assembly.
struct AssemblyParams {
  double mass = 146.0;              ///< car + both lifters [kg]
  double inertia = 50.0;            ///< about the car centre [kg m^2]
  double friction_force = 86.0;     ///< rolling friction, constant magnitude [N]
  double friction_torque = 34.4;    ///< rolling friction moment [N m]
  double static_factor = 1.2;       ///< stiction limit / rolling friction
  double stick_speed = 1e-4;        ///< below this speed the body may stick [m/s]
  double stick_rate = 1e-4;         ///< below this yaw rate it may stick [rad/s]
};

/// The carried assembly as a planar rigid body. Rolling friction has constant
/// magnitude and opposes the velocity of the car centre (and a constant moment
/// opposes the yaw rate). At rest (Karnopp model) it sticks while the applied
/// force stays within static_factor times the rolling friction, and likewise
/// for the moment; translation and rotation stick independently.
class Assembly {
 public:
  Assembly(const AssemblyParams& params, const Vec3& pose);

  /// Advances by dt under the applied wrench (world frame, about the centre);
  /// semi-implicit Euler with friction that never reverses the motion.
  void step(double dt, const Vec3& applied) noexcept;

  const Vec3& pose() const noexcept { return pose_; }
  const Vec3& twist() const noexcept { return vel_; }
  /// The friction wrench of the last step (world frame).
  const Vec3& friction() const noexcept { return friction_; }
  const AssemblyParams& params() const noexcept { return params_; }
  void setPose(const Vec3& p) noexcept { pose_ = p; vel_.setZero(); }

 private:
  AssemblyParams params_;
  Vec3 pose_;
  Vec3 vel_ = Vec3::Zero();
  Vec3 friction_ = Vec3::Zero();
};

/// Stiffness and damping of the base-lifter coupling, in the lifter's frame
/// (x, y [N/m], theta [N m/rad]; damping likewise per second).
struct CouplingParams {
  Vec3 stiffness{2e4, 2e4, 5e3};
  Vec3 damping{725.0, 725.0, 212.0};
};

/// Wrench on the robot (its base frame, at the base origin) from a coupling
/// whose lifter end sits at `anchor` in the car frame, and the reaction on
/// the assembly (world frame, about the car centre).
struct CouplingWrench {
  Vec3 on_robot_body;
  Vec3 on_assembly_world;
};
CouplingWrench couplingWrench(const CouplingParams& c, const Vec3& anchor, const Vec3& base_pose,
                              const Vec3& base_twist, const Vec3& car_pose, const Vec3& car_twist) noexcept;

/// Noise on what the robots measure (standard deviations).
struct SensorNoise {
  double force = 0.0;      ///< [N] per axis
  double moment = 0.0;     ///< [N m]
  double steer = 0.0;      ///< encoder [rad]
  double wheel_rate = 0.0; ///< relative wheel-rate error (e.g. 0.01 = 1 %)
  double wheel_bias = 0.0; ///< relative wheel-rate bias of robot 1 vs robot 0 (odometry drift)
};

/// Everything that defines a two-robot rig.
struct RigParams {
  AssemblyParams assembly;
  CouplingParams coupling;
  control::CasterGeometry geometry;
  CasterLimits limits;
  /// Nominal pose of each robot base in the car frame (= its lifter anchor).
  std::array<Vec3, 2> anchors{Vec3(0.0, 0.8, 0.0), Vec3(0.0, -0.8, 0.0)};
  SensorNoise noise;
  double initial_steer = 0.0;  ///< casters' angle at start [rad]
  int substeps = 2;            ///< physics substeps per step() call
  std::uint64_t seed = 1;
};

/// A car carried by two robots (index 0 and 1).
class Rig {
 public:
  Rig(const RigParams& params, const Vec3& car_pose);

  void command(int robot, const control::CasterState& target) noexcept;
  /// Advances the whole rig by dt (params.substeps physics substeps).
  void step(double dt) noexcept;

  /// What robot i's force sensor reads: the wrench on the robot in its base
  /// frame at the base origin, with noise. Sampled at the last step.
  const Vec3& sensorWrench(int robot) const noexcept { return sensed_[idx(robot)]; }
  /// What robot i's caster encoders read (noisy), sampled at the last step.
  const control::CasterState& encoders(int robot) const noexcept { return encoders_[idx(robot)]; }

  const SimBase& base(int robot) const noexcept { return bases_[idx(robot)]; }
  const Assembly& assembly() const noexcept { return assembly_; }
  /// Noise-free wrench on robot i (base frame), for logging and checks.
  const Vec3& trueWrench(int robot) const noexcept { return true_wrench_[idx(robot)]; }
  const RigParams& params() const noexcept { return params_; }

 private:
  static std::size_t idx(int robot) noexcept { return robot == 0 ? 0u : 1u; }
  void sample() noexcept;

  RigParams params_;
  std::array<SimBase, 2> bases_;
  Assembly assembly_;
  std::array<CouplingWrench, 2> couplings_{};  // at the state of the last sample()
  std::array<Vec3, 2> true_wrench_{Vec3::Zero(), Vec3::Zero()};
  std::array<Vec3, 2> sensed_{Vec3::Zero(), Vec3::Zero()};
  std::array<control::CasterState, 2> encoders_{};
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace icart::sim
