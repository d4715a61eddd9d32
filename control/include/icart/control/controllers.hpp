#pragma once
/// @file Leader and follower controllers (sections 4-5 of the paper) and the
/// base tracker that turns a control-point target into a base twist.
///
/// Both robots use the car centre as their control point. Every pose, rate
/// and wrench here is in the world frame at the car centre.
#include "icart/control/estimator.hpp"
#include "icart/control/impedance.hpp"
#include "icart/control/types.hpp"

#include <cmath>

namespace icart::control {

/// Parameters shared by the leader and the follower.
struct ControllerParams {
  ImpedanceParams impedance;
  EstimatorGains estimator;
  double dt = 1e-3;                          ///< control period [s]
  Compensation mode = Compensation::kOn;     ///< how eq. 16 is formed
  /// kImproved only: time constant [s] of the leader's reference shift.
  double improved_tau = 1.0;
  /// kImproved only: the shift follows dx_fr/2 only while the reference
  /// moves faster than this [m/s] (rolling friction is what dx_fr measures
  /// then) and is held otherwise.
  double improved_min_speed = 0.002;
  /// How long [s] the leader's reference must have been still before the
  /// leader reports it at rest (the follower's estimate settles meanwhile).
  double rest_settle_time = 3.0;
  /// kImproved only: time constant [s] with which, at rest, the follower
  /// moves its estimate onto its own motion error (x_ef' = dx_f / tau),
  /// unloading its spring.
  double rest_unload_tau = 2.0;
  /// Force deadband applied to the measured wrench before the impedance
  /// model (per axis: N, N, N m): f' = sign(f) max(0, |f| - band). It keeps
  /// sensor noise from walking a robot at rest; zero disables it.
  Vec3 force_deadband = Vec3::Zero();
  /// Where this robot holds the car: its lifter's anchor in the car frame
  /// [m]. Zero (the paper's form): M, D and K are diagonal at the car
  /// centre, so a robot that pulls from beside the car reads the pull's
  /// lever as a moment and its model turns. Non-zero: they are diagonal at
  /// the anchor, M_c = T^T M T (likewise D, K) with T the map from a
  /// displacement of the car centre to one of the anchor: a pull moves the
  /// model without turning it, and only the coupling's own moment turns it
  /// (docs/control.md, "Impedance at the anchor").
  Vec2 anchor = Vec2::Zero();
  /// The follower's motion error fed to the estimator counts its coupling's
  /// deflection (RobotFrontEnd::Measurement::deflection) with its model's
  /// displacement: the leader's dx_fr is formed from the car pose it
  /// measures through its own deflected coupling, and with a load that
  /// deflects the couplings as much as the model moves (a stiff model on a
  /// heavy car) eq. 16 holds only if both count it (docs/control.md).
  bool count_deflection = false;
};

/// The deadband of ControllerParams::force_deadband. Real-time safe.
inline Vec3 deadband(const Vec3& f, const Vec3& band) noexcept {
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    const double m = std::abs(f(i)) - band(i);
    out(i) = m > 0.0 ? std::copysign(m, f(i)) : 0.0;
  }
  return out;
}

/// What a controller asks its base to do: the control point should be at
/// `pose` and moving at `rate` (reference + motion error, and its rate).
struct ControlTarget {
  Vec3 pose = Vec3::Zero();
  Vec3 rate = Vec3::Zero();
};

/// The leader: it alone is given the reference x_d(t).
///
/// Each period, with x its measured control-point pose and f its measured
/// wrench:
///   dx_fr = 2 x - r - H r               (eq. 18, H its own copy of the follower's loop)
///   M ddx_l + D dx_l' + K dx_l = f      (eq. 1)
///   target = r + dx_l
/// where r = x_d, except in kImproved mode, where r = x_d - c and the shift c
/// follows dx_fr / 2 through a first-order lag of time constant tau:
///   c' = (dx_fr / 2 - c) / tau.
/// In steady motion dx_fr / 2 = K^-1 f_fr / 2 (each robot's friction share),
/// so the shifted reference puts the pair's compliance offset back on x_d:
/// the car ends on x_d while each robot still carries half the friction.
/// c adapts only while the reference moves faster than improved_min_speed;
/// below it (stopping, or still) it is released, c' = -c / tau: at rest
/// stiction, not rolling friction, sets the force, and holding c would
/// pre-load a car that stiction holds on x_d. The follower never sees x_d or c; it gets
/// dx_fr only (computed against r). Derivation: docs/control.md.
/// step() is real-time safe.
class LeaderController {
 public:
  struct State {
    ImpedanceModel::State imp;
    ReferenceModel::State href;     ///< the leader's copy of H
    Vec3 shift = Vec3::Zero();      ///< c (kImproved only)
    Vec3 dx_fr = Vec3::Zero();      ///< last friction displacement, to send
    bool reference_at_rest = true;  ///< r has been still for rest_settle_time; sent with dx_fr
    double still_time = 0.0;        ///< how long r has been still [s]
    Vec3 reference = Vec3::Zero();  ///< r, the reference actually used
  };

  /// Throws std::invalid_argument on invalid parameters (see ImpedanceModel,
  /// EstimatorIntegrator; improved_tau must be positive).
  explicit LeaderController(const ControllerParams& params);

  /// State at rest at control-point pose x0 (the follower starts there too).
  State initial(const Vec3& x0) const noexcept;

  /// One control period. x_d, xd_rate: reference and its rate; x: measured
  /// control-point pose; f: measured wrench at the control point.
  ControlTarget step(State& s, const Vec3& x_d, const Vec3& xd_rate, const Vec3& x, const Vec3& f) const noexcept;

  const ControllerParams& params() const noexcept { return params_; }

 private:
  ControllerParams params_;
  ImpedanceModel imp_;
  ReferenceModel href_;
};

/// The follower: estimates the leader's reference from its own force and
/// the leader's low-rate dx_fr (held between messages):
///   M ddx_f + D dx_f' + K dx_f = f_f    (eq. 2)
///   u = dx_df = 2 dx_f - dx_fr          (eq. 16, corrected; see Compensation)
///   w' = b u,  x_ef' = a u + w          (G = (a s + b)/s^2)
///   target = x_ef + dx_f
/// step() is real-time safe.
class FollowerController {
 public:
  inline static const Vec3 kNoDeflection = Vec3::Zero();
  struct State {
    ImpedanceModel::State imp;
    EstimatorIntegrator::State est;
    Vec3 u = Vec3::Zero();  ///< last trajectory error fed to G
  };

  explicit FollowerController(const ControllerParams& params);

  State initial(const Vec3& x0) const noexcept;

  /// One control period with the held dx_fr and the measured wrench f.
  /// While the leader reports its reference at rest (`reference_at_rest`,
  /// carried with dx_fr; it is not x_d), G is switched off: its integrator
  /// w is zeroed and the estimate holds (kImproved: it only unloads the
  /// follower's spring, x_ef' = dx_f / rest_unload_tau). At rest the car is held by stiction,
  /// the forces no longer carry the reference's motion, and integrating
  /// them through the type-2 G against the stuck car (with the caster
  /// base's deadband for small lateral motions) grows into a lateral limit
  /// cycle; a first-order unload cannot. docs/control.md.
  ControlTarget step(State& s, const Vec3& dx_fr, const Vec3& f, bool reference_at_rest = false) const noexcept {
    return step(s, dx_fr, f, reference_at_rest, kNoDeflection);
  }
  /// The same, with the coupling's deflection at the control point
  /// (RobotFrontEnd::Measurement::deflection), which the motion error
  /// counts with ControllerParams::count_deflection.
  ControlTarget step(State& s, const Vec3& dx_fr, const Vec3& f, bool reference_at_rest,
                     const Vec3& deflection) const noexcept;

  const ControllerParams& params() const noexcept { return params_; }

 private:
  ControllerParams params_;
  ImpedanceModel imp_;
  EstimatorIntegrator est_;
};

/// Gains and limits of the base tracker.
struct BaseTrackerParams {
  Vec3 kp{3.0, 3.0, 3.0};  ///< position feedback [1/s]
  double max_speed = 1.5;     ///< [m/s]
  double max_yaw_rate = 1.5;  ///< [rad/s]
};

/// Turns a control-point target into a body twist for a base docked at
/// `base_in_car` (the base's nominal pose in the car frame): the base's
/// target is target (+) base_in_car, and the command is the target's rate
/// (rigid-body transfer to the base) plus kp times the pose error, limited.
/// Real-time safe.
class BaseTracker {
 public:
  explicit BaseTracker(const BaseTrackerParams& params);

  /// Body-frame twist command for the base at world pose `base_pose`.
  Vec3 bodyTwist(const ControlTarget& target, const Vec3& base_in_car, const Vec3& base_pose) const noexcept;

  /// The control point (car centre) implied by a base pose.
  static Vec3 controlPoint(const Vec3& base_pose, const Vec3& base_in_car) noexcept {
    return compose(base_pose, inverse(base_in_car));
  }

  /// The same, corrected for the coupling's deflection: a robot knows its
  /// own coupling stiffness, so its sensed wrench f (base frame) tells where
  /// the lifter sits relative to the base: (f_x/k_x, f_y/k_y, m/k_theta).
  static Vec3 controlPoint(const Vec3& base_pose, const Vec3& base_in_car, const Vec3& body_wrench,
                           const Vec3& coupling_stiffness) noexcept {
    const Vec3 lifter = body_wrench.cwiseQuotient(coupling_stiffness);
    return compose(compose(base_pose, lifter), inverse(base_in_car));
  }

 private:
  BaseTrackerParams params_;
};

}  // namespace icart::control
