#pragma once
/// @file The simulated garage: every robot of a layout (a caster-driven
/// base with a lifter and a force sensor), every car (resting on its tyres
/// when parked, and carried as one assembly with rolling friction when both
/// robots of a pair have lifted it), odometry with drift and noise options,
/// and an independent collision monitor (FCL, not the planner's checks)
/// that records any contact between robots, cars, walls and pillars.
///
/// A robot's lifter engages a car when it is raised with the robot at one
/// of the car's two docked poses (within a tolerance); its force sensor
/// then reads the coupling between base and lifter. A car with both lifters
/// engaged moves as the assembly under the two couplings; with one or none
/// it rests where it is. No I/O here; step() allocates only when it records
/// a new contact.
#include "icart/control/caster.hpp"
#include "icart/layout/layout.hpp"
#include "icart/hw/protocol.hpp"
#include "icart/sim/rig.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace icart::sim {

/// A car in the garage at start.
struct CarPlacement {
  std::string id;
  Vec3 pose = Vec3::Zero();
  double length = 0.0;  ///< [m]; 0: the layout's max_car
  double width = 0.0;
  double mass_kg = 0.0;  ///< [kg]; 0: assumed from its size (layout::nominal_car_mass_kg)
};

/// How a carried car rolls: its weight and the two lifters' rest on the
/// lifters' load wheels, under the car's tyres (docs/sim.md, "The carried
/// assembly").
struct CarriageParams {
  /// What a carried car weighs in the simulation. kCar: each car's own
  /// assembly (assembly_for_car). kPaperCart: every car is carried as the
  /// paper's rig, the 86 kg town cart on two lifters (AssemblyParams'
  /// defaults, 146 kg, 86 N), whatever its size and mass.
  enum class Model : std::uint8_t { kPaperCart, kCar };
  Model model = Model::kCar;
  double lifter_mass_kg = 30.0;     ///< each of the two lifters [kg]
  /// Rolling resistance of the load wheels, of the weight they carry:
  /// polyurethane on concrete is quoted at 0.01-0.02 (real-cars notes).
  double rolling_coefficient = 0.015;
  double static_factor = 1.2;       ///< stiction limit / rolling friction
  double stick_speed = 1e-4;        ///< [m/s]
  double stick_rate = 1e-4;         ///< [rad/s]
};

/// The carried assembly of one car: its mass and the lifters', the car's
/// yaw inertia (layout::car_yaw_inertia) plus the lifters' at the docked
/// offset `lifter_offset_m` from the centre, rolling friction of
/// rolling_coefficient x the weight, and a friction moment of that force at
/// the load wheels' distance from the centre (half the diagonal of the
/// wheelbase x track rectangle).
AssemblyParams assembly_for_car(const CarriageParams& carriage, double car_mass_kg, const layout::CarSpec& car,
                                double lifter_offset_m);

/// Standard gravity [m/s^2].
inline constexpr double kGravity = 9.80665;

/// Odometry error of one robot's wheel encoders (drift = bias).
struct OdometryNoise {
  double wheel_rate = 0.0;  ///< relative noise per reading
  double wheel_bias = 0.0;  ///< relative bias (drift)
  double steer = 0.0;       ///< [rad]
};

/// Each robot's absolute localiser (a lidar matched to the garage's map, or
/// floor markers): a fix of its base pose every 1 / rate_hz, with Gaussian
/// noise, delivered latency_s after it was measured. The robots' fixes are
/// spread evenly over the period, as unsynchronised localisers would be.
struct PoseFixParams {
  double rate_hz = 0.0;                 ///< 0: no fixes (dead reckoning only)
  double noise_m = 0.01;                ///< per axis, 1 sigma
  double noise_rad = 0.2 * 3.14159265358979323846 / 180.0;
  double latency_s = 0.0;               ///< measurement to delivery
};
/// A fix as delivered.
struct PoseFix {
  Vec3 pose = Vec3::Zero();
  double measured_t = 0.0;
};

struct GarageWorldOptions {
  layout::Layout layout;
  std::vector<CarPlacement> cars;
  control::CasterGeometry geometry;
  CasterLimits limits;
  /// The garage robots' couplings: the rig's in translation, ten times its
  /// torsion (5e4 N m/rad, damping likewise). A robot pulls a car along its
  /// side from 1.4-1.5 m off its centre; with real masses the rig's 5e3 N
  /// m/rad let the car turn against the pair by up to 5 degrees in the
  /// transport envelope, and touch (docs/control.md, "Real masses").
  CouplingParams coupling{Vec3(2e4, 2e4, 5e4), Vec3(725.0, 725.0, 2120.0)};
  CarriageParams carriage;  ///< each carried car's assembly follows from it (assembly_for_car)
  double force_noise = 0.0;  ///< [N] per axis
  double moment_noise = 0.0;
  std::vector<OdometryNoise> odometry;  ///< per robot (missing: exact)
  PoseFixParams pose_fix;
  double dock_tolerance_m = 0.05;
  double dock_tolerance_rad = 0.05;
  int substeps = 2;
  int monitor_every = 10;  ///< collision checks every this many steps
  std::uint64_t seed = 1;
};

/// A contact the monitor saw (one per episode: recorded when two objects
/// start touching).
struct WorldContact {
  double t = 0.0;
  std::string a, b;  ///< "robot R1", "car C3", "pillar 4", "wall north", ...
};

/// The closest two robots came (footprint to footprint, 0 when they
/// overlap), over the monitor's checks; or, for minCarriedClearance, the
/// closest a robot came to the car its lifter holds (a: the robot, b: the car).
struct RobotClearance {
  double m = -1.0;  ///< < 0: nothing measured yet
  double t = 0.0;   ///< when
  std::string a, b; ///< robot ids (robot and car ids)
};

/// Distance between two rectangles (length along the heading x width) at
/// poses a and b: 0 when they overlap.
double rectangleDistance(const Vec3& a, double la, double wa, const Vec3& b, double lb, double wb) noexcept;

class GarageWorld {
 public:
  /// Robots start at their homes. Throws std::invalid_argument on bad options.
  explicit GarageWorld(const GarageWorldOptions& options);
  ~GarageWorld();
  GarageWorld(const GarageWorld&) = delete;
  GarageWorld& operator=(const GarageWorld&) = delete;

  int robotCount() const noexcept;
  /// Index of a robot id, or -1.
  int robotIndex(const std::string& id) const noexcept;
  const std::string& robotId(int i) const;
  int carCount() const noexcept;
  const std::string& carId(int c) const;

  /// Adds a car resting at its pose (a car driven into a bay). Throws
  /// std::invalid_argument for a duplicate id or bad dimensions.
  void addCar(const CarPlacement& car);
  /// Takes a resting car out (driven away from an exit bay). Throws
  /// std::invalid_argument for an unknown, gone or lifted car.
  void removeCar(const std::string& id);
  /// False once a car has been removed (its index stays valid).
  bool carPresent(int car) const noexcept;

  void command(int robot, const control::CasterState& target, hw::Lift lift) noexcept;
  /// Places a robot (scenario setup; at rest).
  void setRobotPose(int robot, const Vec3& pose);
  /// Stops a robot whose agent is gone (wheels decelerate, lifter stays).
  void halt(int robot) noexcept;
  void step(double dt);

  double time() const noexcept;
  const Vec3& basePose(int robot) const noexcept;
  const control::CasterState& encoders(int robot) const noexcept;
  const Vec3& sensorWrench(int robot) const noexcept;
  /// The fix delivered in the last step(), if one was.
  bool poseFix(int robot, PoseFix& out) const noexcept;
  bool lifted(int robot) const noexcept;      ///< its lifter holds a car
  int liftedCar(int robot) const noexcept;    ///< that car, or -1
  Vec3 carPose(int car) const noexcept;
  bool carCarried(int car) const noexcept;
  /// The car's mass [kg] (its placement's, or the one assumed from its size).
  double carMass(int car) const noexcept;
  /// The assembly a car is carried as (built when both lifters engage).
  AssemblyParams carAssembly(int car) const;
  const std::vector<WorldContact>& contacts() const noexcept;
  /// The smallest robot-robot clearance seen by the monitor (every check).
  const RobotClearance& minRobotClearance() const noexcept;
  /// The smallest clearance between a robot and the car it carries (both
  /// lifters engaged), every check: the dock gap less what the couplings'
  /// deflection, the torsion above all, takes of it.
  const RobotClearance& minCarriedClearance() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Parses "ID@SLOT", "ID@BAY" or "ID@x,y,theta_deg", each optionally with
/// ":LxW" (metres) or ":LxW:MASS" (kg) after it, against a layout;
/// throws std::invalid_argument naming what is wrong.
CarPlacement parseCarPlacement(const std::string& text, const layout::Layout& layout);

}  // namespace icart::sim
