#include "icart/control/pose_filter.hpp"

#include <algorithm>
#include <cmath>

namespace icart::control {

Vec3 PoseCorrection::apply(const Vec3& p) const noexcept {
  const Vec2 xy = rotate(angle, p.head<2>()) + offset;
  return {xy.x(), xy.y(), wrapAngle(p.z() + angle)};
}

PoseCorrection PoseCorrection::after(const PoseCorrection& first) const noexcept {
  return {wrapAngle(angle + first.angle), rotate(angle, first.offset) + offset};
}

PoseCorrection PoseCorrection::inverse() const noexcept { return {-angle, -rotate(-angle, offset)}; }

PoseFilter::PoseFilter(const PoseFilterParams& params) noexcept : p_(params) { reset(0.0, Vec3::Zero()); }

void PoseFilter::reset(double t, const Vec3& odometry) noexcept {
  count_ = 0;
  newest_ = 0;
  pending_ = {};
  frame_ = {};
  var_m_ = p_.initial_sigma_m * p_.initial_sigma_m;
  var_rad_ = p_.initial_sigma_rad * p_.initial_sigma_rad;
  driven_m_ = turned_rad_ = since_s_ = 0.0;
  record(t, odometry);
}

void PoseFilter::record(double t, const Vec3& corrected) noexcept {
  const Vec3 odometry = frame_.identity() ? corrected : frame_.inverse().apply(corrected);
  if (count_ > 0) {
    const Entry& last = history_[newest_];
    driven_m_ += std::hypot(odometry.x() - last.pose.x(), odometry.y() - last.pose.y());
    turned_rad_ += std::abs(wrapAngle(odometry.z() - last.pose.z()));
    since_s_ += std::max(0.0, t - last.t);
    newest_ = (newest_ + 1) % kHistory;
  }
  history_[newest_] = {t, odometry};
  if (count_ < kHistory) ++count_;
}

bool PoseFilter::odometry_at(double t, Vec3& out) const noexcept {
  for (std::size_t k = 0; k < count_; ++k) {
    const Entry& e = history_[(newest_ + kHistory - k) % kHistory];
    if (e.t <= t + 1e-9) {
      out = frame_.apply(e.pose);
      return true;
    }
  }
  return false;
}

void PoseFilter::grow_variances() noexcept {
  const double dm = p_.drift_per_m * driven_m_;
  const double dr = p_.heading_drift_per_m * driven_m_ + p_.heading_drift_per_rad * turned_rad_;
  var_m_ += dm * dm + p_.floor_m_per_sqrt_s * p_.floor_m_per_sqrt_s * since_s_;
  var_rad_ += dr * dr + p_.floor_rad_per_sqrt_s * p_.floor_rad_per_sqrt_s * since_s_;
  driven_m_ = turned_rad_ = since_s_ = 0.0;
}

bool PoseFilter::fuse(double measured_t, const Vec3& fix) noexcept {
  grow_variances();
  Vec3 odometry;
  if (!odometry_at(measured_t, odometry)) {
    ++ignored_;
    return false;
  }
  const Vec3 estimate = pending_.apply(odometry);
  const Vec2 d_xy = fix.head<2>() - estimate.head<2>();
  const double d_th = wrapAngle(fix.z() - estimate.z());
  const double r_m = p_.fix_noise_m * p_.fix_noise_m, r_rad = p_.fix_noise_rad * p_.fix_noise_rad;
  const double g = p_.gate_sigmas;
  if (d_xy.squaredNorm() > g * g * 2.0 * (var_m_ + r_m) || d_th * d_th > g * g * (var_rad_ + r_rad)) {
    ++ignored_;
    return false;
  }
  const double k_m = var_m_ / (var_m_ + r_m), k_rad = var_rad_ / (var_rad_ + r_rad);
  // Turn by k_rad d_th about the estimate, then shift by k_m d_xy: the
  // correction c(p) = R(a) (p - e) + e + s composed after the pending one.
  const double a = k_rad * d_th;
  const Vec2 e = estimate.head<2>();
  pending_.offset = rotate(a, pending_.offset - e) + e + k_m * d_xy;
  pending_.angle = wrapAngle(pending_.angle + a);
  var_m_ *= 1.0 - k_m;
  var_rad_ *= 1.0 - k_rad;
  ++used_;
  return true;
}

void PoseFilter::applied() noexcept {
  frame_ = pending_.after(frame_);
  pending_ = {};
}

PoseCorrection PoseFilter::take(double fraction, const Vec3& odometry) noexcept {
  const double a = std::clamp(fraction, 0.0, 1.0);
  const Vec2 o = odometry.head<2>();
  const Vec2 d = pending_.apply(odometry).head<2>() - o;
  // q(p) = R(b) (p - o) + o + a d, as a rotation about the origin and a shift.
  PoseCorrection q;
  q.angle = a * pending_.angle;
  q.offset = o - rotate(q.angle, o) + a * d;
  // What is left: pending after the inverse of q.
  const double rest = pending_.angle - q.angle;
  pending_.offset = pending_.offset + rotate(pending_.angle, o) - rotate(rest, o + a * d);
  pending_.angle = rest;
  frame_ = q.after(frame_);
  return q;
}

double PoseFilter::sigma_m() const noexcept { return std::sqrt(var_m_); }
double PoseFilter::sigma_rad() const noexcept { return std::sqrt(var_rad_); }

}  // namespace icart::control
