#pragma once
/// @file Planar types shared by the controller: poses, twists and wrenches
/// as fixed-size Eigen vectors (x, y, theta). Real-time safe: no allocation.
#include <Eigen/Core>
#include <cmath>

namespace icart::control {

/// A planar vector (x, y, theta) or its rates, or a wrench (fx, fy, mz).
using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;
using Mat3 = Eigen::Matrix3d;

/// Wraps an angle to (-pi, pi].
inline double wrapAngle(double a) noexcept {
  constexpr double kPi = 3.14159265358979323846;
  if (a > -kPi && a <= kPi) return a;  // the usual case, without fmod
  if (a > kPi && a <= 3.0 * kPi) return a - 2.0 * kPi;
  if (a <= -kPi && a > -3.0 * kPi) return a + 2.0 * kPi;
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

/// Pose difference a - b with the angle wrapped (a small-error difference,
/// used for motion errors such as dx = x - x_d).
inline Vec3 poseDiff(const Vec3& a, const Vec3& b) noexcept {
  return {a.x() - b.x(), a.y() - b.y(), wrapAngle(a.z() - b.z())};
}

/// SE(2) composition a (+) b: b expressed in a's frame, returned in a's parent frame.
inline Vec3 compose(const Vec3& a, const Vec3& b) noexcept {
  const double c = std::cos(a.z()), s = std::sin(a.z());
  return {a.x() + c * b.x() - s * b.y(), a.y() + s * b.x() + c * b.y(), wrapAngle(a.z() + b.z())};
}

/// SE(2) inverse.
inline Vec3 inverse(const Vec3& a) noexcept {
  const double c = std::cos(a.z()), s = std::sin(a.z());
  return {-c * a.x() - s * a.y(), s * a.x() - c * a.y(), -a.z()};
}

/// Rotates a planar vector by angle th.
inline Vec2 rotate(double th, const Vec2& v) noexcept {
  const double c = std::cos(th), s = std::sin(th);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

/// Velocity (world frame) of a point at offset r (world frame) from a body
/// moving with world twist t = (vx, vy, omega): v + omega x r.
inline Vec2 pointVelocity(const Vec3& t, const Vec2& r) noexcept {
  return {t.x() - t.z() * r.y(), t.y() + t.z() * r.x()};
}

/// Moves a wrench (f, m) measured at a point p to the reference point q:
/// the force is unchanged and the moment gains (p - q) x f.
inline Vec3 shiftWrench(const Vec3& w, const Vec2& p, const Vec2& q) noexcept {
  const Vec2 r = p - q;
  return {w.x(), w.y(), w.z() + r.x() * w.y() - r.y() * w.x()};
}

}  // namespace icart::control
