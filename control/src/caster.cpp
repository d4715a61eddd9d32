#include "icart/control/caster.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icart::control {

CasterKinematics::CasterKinematics(const CasterGeometry& geometry) : geom_(geometry) {
  if (!(geom_.wheel_radius > 0.0)) throw std::invalid_argument("caster: wheel_radius must be positive");
  if ((geom_.positions[0] - geom_.positions[1]).norm() < 1e-6)
    throw std::invalid_argument("caster: the two casters must not coincide");
  Eigen::Matrix<double, 4, 3> a;
  for (int i = 0; i < 2; ++i) {
    const Vec2& r = geom_.positions[static_cast<std::size_t>(i)];
    a.row(2 * i) << 1.0, 0.0, -r.y();
    a.row(2 * i + 1) << 0.0, 1.0, r.x();
  }
  pinv_ = (a.transpose() * a).inverse() * a.transpose();
}

CasterState CasterKinematics::inverse(const Vec3& t, const std::array<double, 2>& current) const noexcept {
  constexpr double kPi = 3.14159265358979323846;
  CasterState out;
  for (std::size_t i = 0; i < 2; ++i) {
    const Vec2& r = geom_.positions[i];
    const Vec2 v(t.x() - t.z() * r.y(), t.y() + t.z() * r.x());
    // The caster turns to the direction of v, or to the opposite one (wheel
    // reversed) if that is nearer by more than kFlipMargin: with no margin a
    // caster at right angles to v (a sideways docking followed by a forward
    // transport) had its target swap sides from one period to the next and
    // never turned. Below hold_speed it keeps its angle.
    double steer = current[i];
    if (v.norm() > geom_.hold_speed) {
      steer = std::atan2(v.y(), v.x());
      if (std::abs(wrapAngle(steer - current[i])) > 0.5 * kPi + kFlipMargin) steer = wrapAngle(steer + kPi);
    }
    out.steer[i] = steer;
    // The wheel drives the part of v along where the caster points now,
    // times cos of the steering error e again: |v| once the caster has
    // turned, |v| cos^2(e) while it turns (below hold_speed, the plain
    // projection). At full speed in a wrong direction the base is pushed off
    // its target, and with the steering-rate limit a force-driven follower
    // then chases its own error (a turn in place went unstable within
    // seconds). cos^2 rather than cos: over 192 sample moves
    // (docs/control.md, "What the steering limits cost") it kept more stable.
    const double along = v.x() * std::cos(current[i]) + v.y() * std::sin(current[i]);
    out.wheel_rate[i] = along * std::max(0.0, std::cos(wrapAngle(steer - current[i]))) / geom_.wheel_radius;
  }
  return out;
}

Vec3 CasterKinematics::forward(const CasterState& m) const noexcept {
  Eigen::Matrix<double, 4, 1> v;
  for (std::size_t i = 0; i < 2; ++i) {
    const double s = m.wheel_rate[i] * geom_.wheel_radius;
    v(static_cast<Eigen::Index>(2 * i)) = s * std::cos(m.steer[i]);
    v(static_cast<Eigen::Index>(2 * i + 1)) = s * std::sin(m.steer[i]);
  }
  return pinv_ * v;
}

Vec3 integrateTwist(const Vec3& pose, const Vec3& t, double dt) noexcept {
  const double mid = pose.z() + 0.5 * t.z() * dt;
  const Vec2 v = rotate(mid, t.head<2>());
  return {pose.x() + v.x() * dt, pose.y() + v.y() * dt, wrapAngle(pose.z() + t.z() * dt)};
}

}  // namespace icart::control
