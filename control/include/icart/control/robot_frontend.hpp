#pragma once
/// @file The robot-side glue between hardware readings and the controllers,
/// shared by the in-process experiment and the robot agent: odometry from
/// the caster encoders, the car pose and wrench at the control point from
/// the robot's own base pose and force sensor, and caster commands from a
/// control target. Real-time safe (update() and command() are noexcept and
/// allocate nothing).
#include "icart/control/caster.hpp"
#include "icart/control/controllers.hpp"
#include "icart/control/pose_filter.hpp"

namespace icart::control {

/// One robot's view of itself while docked to a car.
class RobotFrontEnd {
 public:
  /// What the controllers need each period.
  struct Measurement {
    Vec3 base_pose;      ///< odometry, world frame
    Vec3 control_point;  ///< the car centre as this robot sees it
    Vec3 wrench;         ///< sensed wrench moved to the car centre, world frame
    /// What the coupling's deflection moves the control point by: the car
    /// centre as seen through the deflected coupling, less the one a rigid
    /// coupling would give (world frame).
    Vec3 deflection = Vec3::Zero();
  };

  /// base_in_car: the base's docked pose in the car frame; stiffness: its
  /// own coupling's stiffness (x, y, theta), used to correct the car pose
  /// for the coupling's deflection.
  RobotFrontEnd(const CasterKinematics& kinematics, const BaseTracker& tracker, const Vec3& base_in_car,
                const Vec3& coupling_stiffness) noexcept
      : kin_(&kinematics),
        tracker_(&tracker),
        anchor_(base_in_car),
        car_in_lifter_(inverse(base_in_car)),
        stiffness_(coupling_stiffness) {}

  /// Starts odometry at a known base pose (at rest).
  void reset(const Vec3& base_pose) noexcept {
    odom_ = base_pose;
    last_twist_.setZero();
  }

  /// Integrates one period of odometry from the encoders (trapezoidal: under
  /// the acceleration limit the wheel rates change linearly, so the mean of
  /// two readings is the period's twist) and forms the measurement from the
  /// sensed body-frame wrench.
  Measurement update(const CasterState& encoders, const Vec3& body_wrench, double dt) noexcept {
    const Vec3 twist = kin_->forward(encoders);
    odom_ = integrateTwist(odom_, 0.5 * (twist + last_twist_), dt);
    last_twist_ = twist;
    return measure(body_wrench);
  }

  /// The measurement at the current odometry, without integrating.
  Measurement measure(const Vec3& body_wrench) const noexcept {
    Measurement m;
    m.base_pose = odom_;
    // base (+) lifter deflection (+) car-in-lifter, as BaseTracker::controlPoint,
    // with the base rotation computed once for the pose and the wrench.
    const double c = std::cos(odom_.z()), s = std::sin(odom_.z());
    const Vec3 d = body_wrench.cwiseQuotient(stiffness_);
    const Vec2 lifter(odom_.x() + c * d.x() - s * d.y(), odom_.y() + s * d.x() + c * d.y());
    const double th = odom_.z() + d.z();
    const double cl = std::cos(th), sl = std::sin(th);
    m.control_point = {lifter.x() + cl * car_in_lifter_.x() - sl * car_in_lifter_.y(),
                       lifter.y() + sl * car_in_lifter_.x() + cl * car_in_lifter_.y(),
                       wrapAngle(th + car_in_lifter_.z())};
    const Vec2 rigid(odom_.x() + c * car_in_lifter_.x() - s * car_in_lifter_.y(),
                     odom_.y() + s * car_in_lifter_.x() + c * car_in_lifter_.y());
    m.deflection = {m.control_point.x() - rigid.x(), m.control_point.y() - rigid.y(), d.z()};
    const Vec2 fw(c * body_wrench.x() - s * body_wrench.y(), s * body_wrench.x() + c * body_wrench.y());
    m.wrench = shiftWrench(Vec3(fw.x(), fw.y(), body_wrench.z()), odom_.head<2>(), m.control_point.head<2>());
    return m;
  }

  /// Caster commands that move the base so the control point follows target
  /// (each wheel drives the part of its velocity along where its caster
  /// points now: CasterKinematics::inverse).
  CasterState command(const ControlTarget& target, const CasterState& encoders) const noexcept {
    return kin_->inverse(tracker_->bodyTwist(target, anchor_, odom_), encoders.steer);
  }

  const Vec3& odometry() const noexcept { return odom_; }
  /// Moves the odometry by a localisation's correction (PoseFilter::take).
  void correct(const PoseCorrection& c) noexcept { odom_ = c.apply(odom_); }
  const Vec3& baseInCar() const noexcept { return anchor_; }

 private:
  const CasterKinematics* kin_;
  const BaseTracker* tracker_;
  Vec3 anchor_;
  Vec3 car_in_lifter_;
  Vec3 stiffness_;
  Vec3 odom_ = Vec3::Zero();
  Vec3 last_twist_ = Vec3::Zero();
};

}  // namespace icart::control
