#pragma once
/// @file Kinematics of the two-caster omnidirectional base.
///
/// Each caster has a steered wheel whose contact point lies on the steering
/// axis (no offset), at body position r_i. For a body twist (vx, vy, w) in
/// the body frame the contact point must move with
///   v_i = (vx - w r_iy, vy + w r_ix),
/// so the caster steers to atan2(v_i) and its wheel turns at |v_i| / R
/// (times the cosine of the steering error while the caster is still turning).
/// The base is non-holonomic but omnidirectional once the casters have
/// turned. Going back, the measured steering angles and wheel rates give
/// one velocity per caster; the body twist is their least-squares fit
/// (exact when the casters agree with a rigid motion).
#include "icart/control/types.hpp"

#include <array>

namespace icart::control {

/// Geometry of the base.
struct CasterGeometry {
  std::array<Vec2, 2> positions{Vec2(0.8, 0.0), Vec2(-0.8, 0.0)};  ///< contact points, body frame [m]
  double wheel_radius = 0.1;                                         ///< [m]
  /// Below this contact-point speed [m/s] a caster keeps its steering angle
  /// instead of chasing the direction of a near-zero velocity.
  double hold_speed = 1e-3;
};

/// Steering angles [rad] and wheel rates [rad/s] of both casters.
struct CasterState {
  std::array<double, 2> steer{0.0, 0.0};
  std::array<double, 2> wheel_rate{0.0, 0.0};
};

/// Twist <-> caster maps for one geometry. Immutable; real-time safe.
class CasterKinematics {
 public:
  /// Throws std::invalid_argument if the two casters coincide or R <= 0.
  explicit CasterKinematics(const CasterGeometry& geometry);

  /// Hysteresis of the wheel-reversal choice in inverse() [rad].
  static constexpr double kFlipMargin = 0.1;

  /// Caster targets for a body twist. Each caster turns to the direction of
  /// its contact-point velocity v, or, when that is more than 90 degrees plus
  /// kFlipMargin from its current angle, to the opposite direction with the
  /// wheel reversed (so no caster turns more than 90 degrees plus the margin,
  /// and one at right angles to v turns one way, not back and forth). The
  /// wheel rate is the part of v along the caster's current direction: |v|
  /// once it has turned, less while it is still turning.
  CasterState inverse(const Vec3& body_twist, const std::array<double, 2>& current_steer) const noexcept;

  /// Least-squares body twist from measured steering angles and wheel rates.
  Vec3 forward(const CasterState& measured) const noexcept;

  const CasterGeometry& geometry() const noexcept { return geom_; }

 private:
  CasterGeometry geom_;
  Eigen::Matrix<double, 3, 4> pinv_;  // pseudo-inverse of the 4x3 contact-velocity map
};

/// Integrates a body twist over dt into a world pose (midpoint heading,
/// exact for straight motion and second order for arcs). Real-time safe.
Vec3 integrateTwist(const Vec3& pose, const Vec3& body_twist, double dt) noexcept;

}  // namespace icart::control
